"""``run_trials``: generate an Evans 2010 trial dataset on the direct (ROS-free) simulator path.

    run_trials --grid quick -o trials.npz --progress
    run_trials --grid paper --shard 0/4 -o part0.npz     # a quarter of the 10,504 trials

The trials run in the grid's interleaved order (``TrialGrid.trials(seed)``); ``--shard i/n``
keeps every n-th trial starting at i, so n processes cover the grid exactly once.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from dataclasses import asdict

from xy_stage.trial import ControlSettings, TrialGrid, TrialProtocol, run_trials, save_records

GRIDS: dict[str, Callable[[], TrialGrid]] = {
    'paper': TrialGrid.paper,
    'quick': lambda: TrialGrid.from_ranges((0.08, 0.18), 5, (0.036, 0.216), 4, repeats=1),
}


def _shard(text: str) -> tuple[int, int]:
    try:
        i, n = (int(part) for part in text.split('/'))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f'--shard must be i/n, got {text!r}') from exc
    if not (n >= 1 and 0 <= i < n):
        raise argparse.ArgumentTypeError(f'--shard i/n needs 0 <= i < n, got {text!r}')
    return i, n


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='run_trials', description=__doc__.splitlines()[0])
    parser.add_argument('--grid', choices=sorted(GRIDS), default='quick')
    parser.add_argument('-o', '--output', default='trials.npz')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--shard', type=_shard, default=(0, 1), metavar='I/N')
    parser.add_argument(
        '--latency', type=float, default=None, help='command latency [s] (default: config/defaults.yaml)'
    )
    parser.add_argument(
        '--threshold', type=float, default=None, help='MI threshold [V] (default: config/defaults.yaml)'
    )
    parser.add_argument('--duration', type=float, default=4.0, help='record length [s]')
    parser.add_argument('--progress', action='store_true')
    args = parser.parse_args(argv)
    overrides = {k: v for k, v in (('command_latency', args.latency), ('threshold', args.threshold)) if v is not None}
    settings = ControlSettings.from_defaults(**overrides)
    protocol = TrialProtocol(duration=args.duration)
    grid = GRIDS[args.grid]()
    i, n = args.shard
    specs = grid.trials(seed=args.seed)[i::n]
    records = run_trials(specs, seed=args.seed, progress=args.progress, settings=settings, protocol=protocol)
    metadata = {
        'grid': asdict(grid),
        'grid_name': args.grid,
        'seed': args.seed,
        'shard': [i, n],
        'settings': asdict(settings),
        'protocol': asdict(protocol),
        'path': 'direct',
    }
    path = save_records(args.output, records, metadata=metadata)
    print(f'wrote {path} ({len(records)} trials)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
