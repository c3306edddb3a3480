"""Run every benchmark in bench/ (each writes its results to bench/results/).

make bench                  # all of them
make bench ARGS=sim         # (or: scripts/run.sh bench sim) only bench_sim*.py
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str]) -> int:
    pattern = argv[0] if argv else ''
    scripts = sorted(p for p in HERE.glob('bench_*.py') if pattern in p.stem)
    if not scripts:
        print(f'no benchmark matches {pattern!r}', file=sys.stderr)
        return 2
    failed = []
    for script in scripts:
        print(f'=== {script.name}', flush=True)
        start = time.monotonic()
        code = subprocess.call([sys.executable, str(script)], cwd=HERE.parent)
        print(f'=== {script.name}: exit {code} after {time.monotonic() - start:.0f} s', flush=True)
        if code:
            failed.append(script.name)
    print(f'results in {HERE / "results"}')
    if failed:
        print('failed: ' + ', '.join(failed), file=sys.stderr)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
