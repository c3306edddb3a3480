"""Benchmark of the experiment runners: cost of one run, and the full experiments extrapolated.

    python bench/bench_experiments.py            # writes bench/results/experiments.json

1. lepora2012: one training sweep of the full configuration, shortened to ``--whisks`` whisks
   (simulation, messages and bag writing, exactly as in the experiment): worker seconds per
   simulated second, then the full experiment (12 sweeps of 404 whisks) on this machine's cores.
2. evans2010: the first ``--trials`` trials of the full grid (the first shard's robot and session):
   seconds per trial (wall and CPU), then the full grid (10504 trials) on this machine's cores.
   ``bench_trials.py`` compares the direct trial path's batched stepping with single samples.

One process at a time (no pool), so the numbers are per core; the machine's load average is
recorded with them, since a shared machine slows every run down.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from whisker_bringup.experiments import evans2010, lepora2012, provenance
from whisker_bringup.experiments.config import load_experiment_config
from whisker_bringup.experiments.runner import RunSpec, default_jobs

ROOT = Path(__file__).resolve().parents[1]


def bench_lepora(whisks: int, tmp: Path) -> dict:
    config = load_experiment_config('lepora2012', 'full')
    short = {**config, 'sweep': {**config['sweep'], 'whisks': whisks}}
    spec = lepora2012.plan_runs(short)[4]
    t0 = time.perf_counter()
    context = provenance.RunContext(config=short, code=provenance.code_version())
    stats = lepora2012.record_sweep(spec, str(tmp / spec.name), context)
    wall = time.perf_counter() - t0
    rate = wall / stats['sim_seconds_total']
    cores = default_jobs()
    full_min = rate * lepora2012.expected_sim_seconds(config) / cores / 60.0
    return {
        'run': spec.name,
        'whisks': whisks,
        'wall_s': wall,
        'sim_s': stats['sim_seconds_total'],
        'worker_s_per_sim_s': rate,
        'bag_bytes_per_whisk': stats['bag_bytes'] / whisks,
        'full_estimate_min': full_min,
        'cores': cores,
        'target_min': 20.0,
    }


def bench_evans(trials: int, tmp: Path) -> dict:
    config = load_experiment_config('evans2010', 'full')
    first = evans2010.plan_runs(config)[0]  # its robot and session as the experiment has them
    spec = RunSpec('bench_shard', {**first.params, 'count': trials})
    t0, c0 = time.perf_counter(), time.process_time()
    context = provenance.RunContext(config=config, code=provenance.code_version())
    stats = evans2010.run_shard(spec, str(tmp / spec.name), context)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    per_trial = wall / trials
    cores = default_jobs()
    n = len(evans2010.trial_grid(config))
    return {
        'trials': trials,
        'wall_s': wall,
        's_per_trial': per_trial,
        'cpu_s_per_trial': cpu / trials,
        'sim_s': stats['sim_seconds_total'],
        'shard_bytes_per_trial': stats['shard_bytes'] / trials,
        'full_estimate_min': per_trial * n / cores / 60.0,
        'cores': cores,
        'target_min': 60.0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--whisks', type=int, default=40)
    parser.add_argument('--trials', type=int, default=20)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        load_before = os.getloadavg()[0]
        lepora = bench_lepora(args.whisks, Path(tmp))
        evans = bench_evans(args.trials, Path(tmp))
        load_after = os.getloadavg()[0]
    result = {
        'lepora2012': lepora,
        'evans2010': evans,
        'load_average': [load_before, load_after],
        'python': platform.python_version(),
        'machine': platform.machine(),
        'cpus': os.cpu_count(),
    }
    out = ROOT / 'bench' / 'results' / 'experiments.json'
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    print(json.dumps(result, indent=1))


if __name__ == '__main__':
    main()
