"""Raw MuJoCo real-time factor of the default G1 model for N = 10, 20, 40 whisker segments.

Writes bench/results/sim_raw.json. ``raw_rtf`` (whisker_sim.benchmarking) is the reference
the simulator node's benchmark compares against.

    python bench/bench_sim_raw.py [--seconds 10]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path

import mujoco

from whisker_sim.benchmarking import core_rtf, raw_rtf

RESULTS = Path(__file__).resolve().parent / 'results' / 'sim_raw.json'


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=10.0, help='simulated seconds per measurement')
    parser.add_argument('--segments', type=int, nargs='+', default=[10, 20, 40])
    args = parser.parse_args()
    rows = []
    for n in args.segments:
        raw = raw_rtf(n, args.seconds)
        core = core_rtf(n, args.seconds)
        rows.append(
            dict(
                segments=n,
                raw_rtf=round(raw, 3),
                step_samples_rtf=round(core, 3),
                raw_steps_per_second=round(raw / 0.0005, 1),
            )
        )
        print(f'N={n:3d}: raw RTF {raw:6.2f}  step_samples RTF {core:6.2f}')
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(
        json.dumps(
            dict(
                benchmark='sim_raw',
                model='g1, 1 row of 4 whiskers, hemicylinder_50, 2 Hz whisking 0.3 rad peak',
                timestep=0.0005,
                simulated_seconds=args.seconds,
                mujoco=mujoco.__version__,
                machine=dict(platform=platform.platform(), processor=platform.processor(), cpus=os.cpu_count()),
                results=rows,
            ),
            indent=2,
        )
        + '\n'
    )
    print(f'wrote {RESULTS}')


if __name__ == '__main__':
    main()
