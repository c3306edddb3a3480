"""Benchmark of the full experiment runs on the realistic robot: measured, not extrapolated.

    python bench/bench_full_runs.py                   # collect the committed full runs' timings
    python bench/bench_full_runs.py --run lepora2012  # run that full experiment (one session seed) and time it
    python bench/bench_full_runs.py --run evans2010 --speedup   # and the speed-ups in the same run

Collect (the default): reads the timing every replicate of a committed full run wrote into its
``summary.json`` (docs/results/<experiment>/ and its replicate_<r>/ folders: wall time of
the simulation runs on this machine's cores, as measured when they ran, worker seconds) and
writes bench/results/full_runs.json and full_runs.md beside the targets (2 cores: lepora2012
under 20 min, evans2010 under 60 min).
``--run`` times a fresh full run into a temporary folder instead (minutes to an hour) and writes
bench/results/fresh_<experiment>.json and .md beside the dataset-scale targets (2 cores:
lepora2012 within 3 min, evans2010 within 10 min). ``--speedup`` also measures, in the same
invocation, what the fast paths give over the plain ones on a small part of the work: evans2010's
quick variant with fast-forward against without, lepora2012's sweep with several messages per
physics call against one.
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
#: Dataset-scale targets of a fresh full run (one session seed) on 2 cores.
FRESH_TARGET_MIN = {'lepora2012': 3.0, 'evans2010': 10.0}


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
        summary = json.loads((Path(tmp) / 'out' / 'summary.json').read_text())
    row = {
        'experiment': experiment,
        'full_run_min': wall / 60.0,
        'target_min': FRESH_TARGET_MIN[experiment],
        'runs': len(result.execution.records),
        'worker_s': result.execution.worker_seconds,
        'code': result.code.get('code_version'),
    }
    if experiment == 'evans2010':
        row['scores'] = {r['name']: r['score'] for r in summary['results']}
    return row


def speedup(experiment: str) -> dict:
    """Fast path against plain path on a small part of the work, alternating, in this process."""
    import dataclasses

    from whisker_bringup.experiments import drive, lepora2012, provenance
    from whisker_bringup.experiments.config import load_experiment_config
    from whisker_bringup.experiments.pipeline import run_experiment

    times: dict[str, list[float]] = {'plain': [], 'fast': []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(2):
            for mode in ('plain', 'fast'):
                t0 = time.perf_counter()
                if experiment == 'evans2010':
                    run_experiment(
                        experiment,
                        quick=True,
                        bags=Path(tmp) / f'{mode}{k}' / 'bags',
                        out=Path(tmp) / f'{mode}{k}' / 'out',
                        overrides={'fast_forward': mode == 'fast'},
                        progress=False,
                    )
                else:
                    config = load_experiment_config(experiment, 'full', overrides={'sweep': {'whisks': 40}})
                    rates = drive.GraphRates.sim_defaults()
                    per_batch = rates.messages_per_batch if mode == 'fast' else 1
                    original = drive.GraphRates.sim_defaults
                    drive.GraphRates.sim_defaults = classmethod(  # type: ignore[method-assign]
                        lambda cls: dataclasses.replace(rates, messages_per_batch=per_batch)
                    )
                    try:
                        spec = lepora2012.plan_runs(config)[0]
                        context = provenance.RunContext(config=config, code=provenance.code_version())
                        lepora2012.record_sweep(spec, str(Path(tmp) / f'{mode}{k}'), context)
                    finally:
                        drive.GraphRates.sim_defaults = original  # type: ignore[method-assign]
                times[mode].append(time.perf_counter() - t0)
    what = (
        'quick variant, fast_forward on vs off'
        if experiment == 'evans2010'
        else '40-whisk sweep, 5 vs 1 messages per physics call'
    )
    return {
        'what': what,
        'plain_s': times['plain'],
        'fast_s': times['fast'],
        'ratio': sum(times['plain']) / sum(times['fast']),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--run', choices=sorted(TARGET_MIN), help='time a fresh full run instead of collecting')
    parser.add_argument('--speedup', action='store_true', help='with --run: also the fast paths against the plain ones')
    args = parser.parse_args()
    load = os.getloadavg()[0]
    out = ROOT / 'bench' / 'results'
    out.mkdir(parents=True, exist_ok=True)
    if args.run:
        row = run(args.run)
        if args.speedup:
            row['speedup'] = speedup(args.run)
        row['load_average'] = [load, os.getloadavg()[0]]
        row['cpus'] = os.cpu_count()
        (out / f'fresh_{args.run}.json').write_text(json.dumps(row, indent=1))
        within = 'yes' if row['full_run_min'] <= row['target_min'] else 'no'
        lines = [
            f'# {args.run}: a fresh full run (one session seed, realistic robot), measured',
            '',
            f'{os.cpu_count()} CPUs; load average {load:.1f} before, {os.getloadavg()[0]:.1f} after; '
            f'code {row["code"]}.',
            '',
            '| experiment | runs | full run [min] | target [min] | within |',
            '|---|---|---|---|---|',
            f'| {args.run} | {row["runs"]} | {row["full_run_min"]:.1f} | {row["target_min"]:.0f} | {within} |',
        ]
        if 'speedup' in row:
            sp = row['speedup']
            lines += ['', f'Speed-up measured in the same invocation ({sp["what"]}): **{sp["ratio"]:.2f}x**.']
        (out / f'fresh_{args.run}.md').write_text('\n'.join(lines) + '\n')
        print('\n'.join(lines))
        return
    rows = [r for r in (collect(e) for e in TARGET_MIN) if r is not None]
    result = {'rows': rows, 'load_average': load, 'cpus': os.cpu_count(), 'profile': 'realistic'}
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
