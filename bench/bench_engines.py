"""Benchmark of the execution engines on the same shards: the local process pool against Ray.

    python bench/bench_engines.py [--shards 6]        # writes bench/results/engines.json

The first ``--shards`` shards of ``experiment evans2010 --quick`` (their real simulation, trial
records and bags), executed three times in this run, each into a fresh directory:

1. the local pool with 2 worker processes (the default engine on this machine);
2. Ray with a one-machine cluster of 2 CPUs (``--engine ray --address local``);
3. Ray with a cluster of 1 CPU.

Throughput is shards per second of wall time, the cluster's start-up excluded (it is paid once
per session, not per shard). Reported: Ray / local with 2 workers (target >= 0.9) and Ray 2 / 1
CPUs (target >= 1.8 on a machine with 2 free cores). The machine's load average is recorded too:
a busy machine lowers the scaling.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from whisker_bringup.experiments.engines import RayExecutor
from whisker_bringup.experiments.pipeline import run_experiment
from whisker_bringup.experiments.runner import make_executor

ROOT = Path(__file__).resolve().parents[1]


def timed(executor, shards: int, tmp: Path, name: str) -> float:  # noqa: ANN001 - any Executor
    t0 = time.perf_counter()
    result = run_experiment(
        'evans2010',
        quick=True,
        bags=tmp / name,
        out=tmp / f'out_{name}',
        executor=executor,
        max_runs=shards,
        analyse=False,
        progress=False,
    )
    wall = time.perf_counter() - t0
    assert len(result.execution.executed) == shards, result.execution
    return wall


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--shards', type=int, default=6)
    ap.add_argument('--out', default=str(ROOT / 'bench' / 'results' / 'engines.json'))
    args = ap.parse_args(argv)
    walls: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix='bench-engines-') as tmp_name:
        tmp = Path(tmp_name)
        pool = make_executor(2)
        try:
            walls['local_2'] = timed(pool, args.shards, tmp, 'local_2')
        finally:
            pool.shutdown()
        for cpus in (2, 1):
            ray = RayExecutor(address='local', local_cpus=cpus)
            try:
                walls[f'ray_{cpus}'] = timed(ray, args.shards, tmp, f'ray_{cpus}')
            finally:
                ray.shutdown()
    rate = {k: args.shards / v for k, v in walls.items()}
    result = {
        'machine': {'cpus': os.cpu_count(), 'python': platform.python_version(), 'load_average': os.getloadavg()},
        'shards': args.shards,
        'wall_s': walls,
        'shards_per_s': rate,
        'ray_over_local_2_workers': rate['ray_2'] / rate['local_2'],
        'ray_2_over_1_cpus': rate['ray_2'] / rate['ray_1'],
        'targets': {'ray_over_local_2_workers': 0.9, 'ray_2_over_1_cpus': 1.8},
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=1))
    print(json.dumps(result, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
