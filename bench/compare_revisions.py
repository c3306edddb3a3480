"""Is a change slower? One benchmark on a base revision and on this checkout, alternately, in one run.

    python bench/compare_revisions.py --base 9321d9c --bench bench_experiments [--repeats 3] [-- ARGS]

The base revision is checked out in a temporary git worktree, its workspace built (colcon, as
``scripts/bootstrap.sh`` does) with this checkout's virtual environment, and the benchmark
(``bench/<name>.py ARGS``) runs there and here in turn, ``--repeats`` times each (ABBA order),
so both sides see the same machine and load. Every number in the benchmark's result file
(``bench/results/<name without bench_>.json``) is collected; each side's median and range and
the ratio of the medians (this checkout / base) are written to ``bench/results/compare_<name>.json``
and ``.md``. For a
time a ratio below 1 is faster, for a rate above 1. This checkout's own result file is put back
as it was. Both revisions must share the Python requirements (one environment runs both).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / 'bench' / 'results'


def numbers(value: Any, prefix: str = '') -> dict[str, float]:
    """Every number of a JSON document by its dotted path (list items by index); booleans left out."""
    found: dict[str, float] = {}
    if isinstance(value, dict):
        for key, item in value.items():
            found.update(numbers(item, f'{prefix}{key}.'))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            found.update(numbers(item, f'{prefix}{i}.'))
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        found[prefix.rstrip('.')] = float(value)
    return found


def compare(base_runs: list[dict[str, float]], new_runs: list[dict[str, float]]) -> list[dict[str, Any]]:
    """Per number present in every run of both sides: median and range of each side, and the
    ratio of the medians (this / base). On a shared machine other work slows some runs down;
    the ranges show how much, so that a ratio inside the spread is read as no change."""
    keys = [k for k in base_runs[0] if all(k in r for r in base_runs + new_runs)]
    rows = []
    for key in keys:
        base = [r[key] for r in base_runs]
        new = [r[key] for r in new_runs]
        b, n = statistics.median(base), statistics.median(new)
        rows.append(
            {
                'value': key,
                'base': b,
                'this': n,
                'ratio': (n / b) if b else None,
                'base_range': [min(base), max(base)],
                'this_range': [min(new), max(new)],
            }
        )
    return rows


def _run(checkout: Path, bench: str, args: list[str]) -> dict[str, Any]:
    command = ['bash', str(checkout / 'scripts' / 'run.sh'), 'python', f'bench/{bench}.py', *args]
    started = time.monotonic()
    done = subprocess.run(command, cwd=checkout, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f'{bench} failed in {checkout} (exit {done.returncode}):\n{done.stderr[-2000:]}')
    result = checkout / 'bench' / 'results' / f'{bench.removeprefix("bench_")}.json'
    data = json.loads(result.read_text())
    print(f'  {checkout.name}: {time.monotonic() - started:.0f} s', flush=True)
    return data


def _git(*args: str) -> str:
    return subprocess.run(['git', *args], cwd=ROOT, check=True, capture_output=True, text=True).stdout.strip()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--base', required=True, help='the revision to compare against (commit, tag, branch)')
    parser.add_argument('--bench', required=True, help='a benchmark of bench/, e.g. bench_experiments')
    parser.add_argument('--repeats', type=int, default=3, help='runs per side (default 3)')
    parser.add_argument('args', nargs=argparse.REMAINDER, help='after --: arguments of the benchmark')
    a = parser.parse_args(argv)
    bench = a.bench.removesuffix('.py').removeprefix('bench/')
    if not (ROOT / 'bench' / f'{bench}.py').is_file():
        parser.error(f'--bench: no bench/{bench}.py')
    if a.repeats < 1:
        parser.error(f'--repeats must be >= 1, got {a.repeats}')
    base_commit = _git('rev-parse', '--verify', f'{a.base}^{{commit}}')
    bench_args = a.args[1:] if a.args[:1] == ['--'] else a.args
    own_result = RESULTS / f'{bench.removeprefix("bench_")}.json'
    kept = own_result.read_bytes() if own_result.is_file() else None
    scratch = Path(tempfile.mkdtemp(prefix='compare_'))
    base = scratch / 'base'
    _git('worktree', 'add', '--detach', str(base), base_commit)
    try:
        os.symlink(ROOT / '.venv', base / '.venv')
        built = subprocess.run(
            ['bash', str(base / 'scripts' / 'bootstrap.sh')], cwd=base, capture_output=True, text=True
        )
        if built.returncode:
            raise SystemExit(f'building {base_commit[:12]} failed (exit {built.returncode}):\n{built.stderr[-2000:]}')
        base_runs, new_runs = [], []
        for i in range(a.repeats):
            print(f'round {i + 1} of {a.repeats}', flush=True)
            # Which side runs first alternates (ABBA...), so a drift of the machine over a round
            # (a warm cache, a frequency change) does not favour one side.
            for side, runs in ((base, base_runs), (ROOT, new_runs))[:: 1 if i % 2 == 0 else -1]:
                runs.append(numbers(_run(side, bench, bench_args)))
    finally:
        _git('worktree', 'remove', '--force', str(base))
        shutil.rmtree(scratch, ignore_errors=True)
        if kept is not None:
            own_result.write_bytes(kept)
    rows = compare(base_runs, new_runs)
    this = _git('describe', '--always', '--dirty', '--tags')
    report = {
        'bench': bench,
        'args': bench_args,
        'base': base_commit,
        'this': this,
        'repeats': a.repeats,
        'order': 'alternating, the first side alternating too (ABBA)',
        'machine': platform.machine(),
        'cpus': os.cpu_count(),
        'rows': rows,
    }
    out = RESULTS / f'compare_{bench}'
    out.with_suffix('.json').write_text(json.dumps(report, indent=1) + '\n')
    lines = [
        f'# {bench}: this checkout ({this}) against {base_commit[:12]}\n',
        f'`python bench/compare_revisions.py --base {a.base} --bench {bench} --repeats {a.repeats}'
        + (f' -- {" ".join(bench_args)}' if bench_args else '')
        + f'`: {a.repeats} runs per side, alternating (ABBA), on {os.cpu_count()} cores. Median and range '
        'of each side; ratio = this / base of the medians (for a time below 1 is faster, for a rate above 1).\n',
        '| value | base | this | ratio | base range | this range |',
        '|---|---|---|---|---|---|',
    ]
    for r in rows:
        ratio = '' if r['ratio'] is None else f'{r["ratio"]:.3f}'
        (b0, b1), (t0, t1) = r['base_range'], r['this_range']
        lines.append(
            f'| {r["value"]} | {r["base"]:.6g} | {r["this"]:.6g} | {ratio} | {b0:.4g}-{b1:.4g} | {t0:.4g}-{t1:.4g} |'
        )
    out.with_suffix('.md').write_text('\n'.join(lines) + '\n')
    print(f'wrote {out.with_suffix(".md")}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
