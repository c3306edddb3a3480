"""Benchmark of the full experiment runs on the realistic robot: measured, not extrapolated.

    python bench/bench_full_runs.py                   # collect the committed full runs' timings
    python bench/bench_full_runs.py --run lepora2012  # run that full experiment (one session seed) and time it

Collect (the default): reads the timing every replicate of a committed full run wrote into its
``summary.json`` (docs/results/<experiment>/ and its replicate_<r>/ folders: wall time of
the simulation runs on this machine's cores, as measured when they ran, worker seconds) and
writes bench/results/full_runs.json and full_runs.md beside the targets (2 cores: lepora2012
under 20 min, evans2010 under 60 min).
``--run`` times a fresh full run into a temporary folder instead (minutes to an hour).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_MIN = {'lepora2012': 20.0, 'evans2010': 60.0}


def collect(experiment: str) -> dict | None:
    """The timings of the committed full run of ``experiment`` (None if there is none)."""
    base = ROOT / 'docs' / 'results' / experiment
    summaries = [base / 'summary.json'] + sorted(base.glob('replicate_*/summary.json'))
    reps = []
    for path in summaries:
        if not path.is_file():
            continue
        s = json.loads(path.read_text())
        t = s.get('timing', {})
        if s.get('variant') != 'full':
            continue
        analysis = sum(float(t.get(k, 0.0)) for k in ('train_s', 'evaluate_s', 'classify_s'))
        # A report analysed again from finished runs: the runs' wall time as their done markers recorded it.
        wall = t.get('wall_s') if t.get('runs_executed') else t.get('recorded_wall_s')
        reps.append(
            {
                'summary': str(path.relative_to(ROOT)),
                'wall_s': wall,
                'worker_s': t.get('worker_s'),
                'jobs': t.get('jobs'),
                'analysis_s': analysis,
                'runs_executed': t.get('runs_executed'),
                'runs_skipped': t.get('runs_skipped'),
                'code': s.get('code', {}).get('code_version'),
            }
        )
    if not reps:
        return None
    measured = [r for r in reps if r['wall_s']]
    minutes = [(r['wall_s'] + r['analysis_s']) / 60.0 for r in measured]
    return {
        'experiment': experiment,
        'replicates': reps,
        'full_run_min': (sum(minutes) / len(minutes)) if minutes else None,
        'target_min': TARGET_MIN[experiment],
    }


def run(experiment: str) -> dict:
    from whisker_bringup.experiments.pipeline import run_experiment

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = run_experiment(
            experiment, bags=Path(tmp) / 'bags', out=Path(tmp) / 'out', replicates=1, progress=False
        )
        wall = time.perf_counter() - t0
    return {
        'experiment': experiment,
        'full_run_min': wall / 60.0,
        'target_min': TARGET_MIN[experiment],
        'runs': len(result.execution.records),
        'code': result.code.get('code_version'),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--run', choices=sorted(TARGET_MIN), help='time a fresh full run instead of collecting')
    args = parser.parse_args()
    load = os.getloadavg()[0]
    rows = [run(args.run)] if args.run else [r for r in (collect(e) for e in TARGET_MIN) if r is not None]
    result = {'rows': rows, 'load_average': load, 'cpus': os.cpu_count(), 'profile': 'realistic'}
    out = ROOT / 'bench' / 'results'
    out.mkdir(parents=True, exist_ok=True)
    (out / 'full_runs.json').write_text(json.dumps(result, indent=1))
    lines = [
        '# Full experiment runs on the realistic robot (measured)',
        '',
        f'{os.cpu_count()} CPUs; load average {load:.1f} when collected. One full run = all runs of one '
        'session seed plus the analysis.',
        '',
        '| experiment | replicates | full run [min] | target [min] | within |',
        '|---|---|---|---|---|',
    ]
    for r in rows:
        minutes = r['full_run_min']
        within = 'n/a' if minutes is None else ('yes' if minutes <= r['target_min'] else 'no')
        shown = 'n/a' if minutes is None else f'{minutes:.1f}'
        lines.append(
            f'| {r["experiment"]} | {len(r.get("replicates", [1]))} | {shown} | {r["target_min"]:.0f} | {within} |'
        )
    (out / 'full_runs.md').write_text('\n'.join(lines) + '\n')
    print('\n'.join(lines))


if __name__ == '__main__':
    main()
