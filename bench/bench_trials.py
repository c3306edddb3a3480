"""CPU cost of one Evans 2010 trial on the direct path: batched stepping against sample by sample.

    python bench/bench_trials.py                 # writes bench/results/trials.json and trials.md
    python bench/bench_trials.py --trials 4

The first ``--trials`` trials of the paper's grid (seed 0: the grid's random order mixes radial
distances, speeds and directions) run on the realistic and on the ideal robot, each trial twice
in a row in the same process: sample by sample (``run_trial(..., batched=False)``, how the path
stepped before: one ``step_samples(1)`` and a controller tick per sample) and batched (the
default: one ``step_samples`` call from one controller tick that changes something to the next).
The two alternate trial by trial, so the machine's load falls on both alike. The cost is CPU
seconds of this process per trial; the speed-up is the ratio of the summed CPU seconds (the
median of per-trial ratios beside it). Every pair of records is checked identical.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from whisker_sim.simulator import WhiskerSimulator
from xy_stage.limits import load_stage_limits
from xy_stage.trial import ControlSettings, StageGeometry, TrialGrid, TrialRecord, TrialSpec, run_trial

ROOT = Path(__file__).resolve().parents[1]
PROFILES = ('realistic', 'ideal')
PAPER_TRIALS = len(TrialGrid.paper())


class CountingSim(WhiskerSimulator):
    """The stage-rig simulator, counting its ``step_samples`` calls."""

    calls = 0

    def step_samples(self, n: int, **kwargs: Any) -> np.ndarray:
        self.calls += 1
        return super().step_samples(n, **kwargs)


def same_record(a: TrialRecord, b: TrialRecord) -> bool:
    """Every field equal (arrays bit for bit, NaN where NaN)."""
    for f in fields(TrialRecord):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            if not (x.dtype == y.dtype and np.array_equal(x, y, equal_nan=True)):
                return False
        elif not (x == y or (x != x and y != y)):
            return False
    return True


def timed_trial(
    spec: TrialSpec, sim: CountingSim, kwargs: dict[str, Any], *, batched: bool
) -> tuple[TrialRecord, float, int]:
    """One trial: its record, CPU seconds and ``step_samples`` calls."""
    calls = sim.calls
    t0 = time.process_time()
    rec = run_trial(spec, sim=sim, batched=batched, **kwargs)
    return rec, time.process_time() - t0, sim.calls - calls


def bench_profile(profile: str, specs: list[TrialSpec]) -> dict[str, Any]:
    """Both ways on one profile, trial by trial; the per-trial costs and their ratio."""
    sim = CountingSim(rig='stage', object_name='pole', variability=profile, seed=specs[0].seed)
    kwargs = dict(
        settings=ControlSettings.from_defaults(),
        geometry=StageGeometry.from_robot_config(sim.config),
        limits=load_stage_limits(sim.config),
    )
    run_trial(specs[0], sim=sim, **kwargs)  # warm-up: imports, rollout buffers
    single, batched, calls_single, calls_batched, identical = [], [], [], [], True
    for spec in specs:
        ref, cpu_single, n_single = timed_trial(spec, sim, kwargs, batched=False)
        rec, cpu_batched, n_batched = timed_trial(spec, sim, kwargs, batched=True)
        identical &= same_record(ref, rec)
        single.append(cpu_single)
        batched.append(cpu_batched)
        calls_single.append(n_single)
        calls_batched.append(n_batched)
    per_trial = sum(batched) / len(batched)
    return {
        'trials': len(specs),
        'cpu_s_per_trial_sample_by_sample': sum(single) / len(single),
        'cpu_s_per_trial_batched': per_trial,
        'speedup': sum(single) / sum(batched),
        'speedup_median_of_trials': statistics.median(a / b for a, b in zip(single, batched)),
        'step_calls_per_trial_sample_by_sample': sum(calls_single) / len(specs),
        'step_calls_per_trial_batched': sum(calls_batched) / len(specs),
        'records_identical': bool(identical),
        'paper_grid_cpu_min_batched': per_trial * PAPER_TRIALS / 60.0,
        'paper_grid_cpu_min_sample_by_sample': sum(single) / len(single) * PAPER_TRIALS / 60.0,
    }


def markdown(result: dict[str, Any]) -> str:
    """The results as a Markdown table."""
    lines = [
        '# Evans 2010 direct trial path: CPU per trial',
        '',
        f"{result['trials']} trials of the paper's grid (seed 0) per profile, both ways alternating in one "
        f'process; load average {result["load_average"][0]:.2f} -> {result["load_average"][1]:.2f} '
        f'on {result["cpus"]} CPUs.',
        '',
        '| profile | sample by sample [s/trial] | batched [s/trial] | speed-up (sum) | speed-up (median) '
        '| step_samples calls per trial | records identical | paper grid, 1 core [min] |',
        '|---|---|---|---|---|---|---|---|',
    ]
    for profile in PROFILES:
        r = result[profile]
        lines.append(
            f'| {profile} | {r["cpu_s_per_trial_sample_by_sample"]:.3f} | {r["cpu_s_per_trial_batched"]:.3f} '
            f'| {r["speedup"]:.2f} | {r["speedup_median_of_trials"]:.2f} '
            f'| {r["step_calls_per_trial_sample_by_sample"]:.0f} -> {r["step_calls_per_trial_batched"]:.0f} '
            f'| {"yes" if r["records_identical"] else "NO"} '
            f'| {r["paper_grid_cpu_min_sample_by_sample"]:.0f} -> {r["paper_grid_cpu_min_batched"]:.0f} |'
        )
    return '\n'.join(lines) + '\n'


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--trials', type=int, default=8)
    args = parser.parse_args()
    specs = TrialGrid.paper().trials(seed=0)[: args.trials]
    load_before = os.getloadavg()[0]
    result: dict[str, Any] = {'trials': len(specs)}
    for profile in PROFILES:
        result[profile] = bench_profile(profile, specs)
    result.update(
        load_average=[load_before, os.getloadavg()[0]],
        python=platform.python_version(),
        machine=platform.machine(),
        cpus=os.cpu_count(),
    )
    out = ROOT / 'bench' / 'results'
    out.mkdir(parents=True, exist_ok=True)
    (out / 'trials.json').write_text(json.dumps(result, indent=1))
    (out / 'trials.md').write_text(markdown(result))
    print(markdown(result))
    if not all(result[p]['records_identical'] for p in PROFILES):
        raise SystemExit('batched and sample-by-sample records differ')


if __name__ == '__main__':
    main()
