"""The demo: the G1 head whisks over a hemi-cylinder, perceives shape and position, records.

    make demo                                  # from the repository root (sets up first)
    make demo ROWS=6                           # the full head: 6 rows of 4 whiskers
    demo --object hemicylinder_70 --rtf 2      # the installed executable, options below

It starts the ``demo`` graph of ``config/graphs.yaml`` as separate processes (simulator, whisk
generator, decision node, recorder, and the ``sweep`` node that moves the arm and prints every
percept), waits for the sweep to end, stops every node, and prints a summary: the percepts
against the ground truth and where the bag and the summary are. The decision node uses the
reference model committed under ``bags/reference/`` (trained by the full lepora2012
experiment, see bags/README.md); ``--model`` takes another one. ``--rows N`` (1..6) simulates the
head with N rows of 4 whiskers (``sim.rows``; the default is the graph's, one row): the decision
node scores the whiskers its model was trained on (row 0's), picked by name from the stream.

Then it renders the recorded run as a video, ``<bag>.mp4`` beside the bag with a few PNG
frames (``bag_video.render_bag``: the recorded joint states and head pose drawn offscreen by
MuJoCo, the percepts in the caption); ``--no-video`` skips it, and where no offscreen OpenGL
is available it says why in one line and ends as without it.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
import time
from pathlib import Path

from whisker_bringup.bag import BagError, open_bag
from whisker_bringup.launcher import Launcher
from whisker_perception.node_common import reference_model_path

#: The demo's video: frames per second of simulated time and size [px]. At 15 frames of 640 x 360
#: the 100 s sweep renders in about a minute with Mesa's software rasteriser on 2 cores.
VIDEO_FPS = 15.0
VIDEO_SIZE = (640, 360)
#: Wall-clock limit of the run [s] without ``--timeout``: the one-row head's, and more per extra row
#: (the physics grows with the whiskers: one row keeps up with the demo's twice real time, the
#: six-row head's 100 s sweep took 139 s of wall time on the shared 2-core machine).
TIMEOUT_S = 170.0
TIMEOUT_PER_EXTRA_ROW_S = 60.0


def repository_root() -> Path:
    """The checkout the workspace was built from (the demo writes its outputs there)."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / 'ros2_ws').is_dir() and (parent / 'src').is_dir():
            return parent
    return Path.cwd()


def summarise(summary: dict) -> list[str]:
    """Human-readable lines: decisions, null rate, shape accuracy and position error vs the truth."""
    percepts = summary.get('percepts', [])
    decided = [p for p in percepts if not p['is_null']]
    lines = [f'{len(percepts)} decisions, {len(percepts) - len(decided)} null']
    scored = [p for p in decided if p.get('true_diameter_mm') is not None]
    if scored:
        shape_ok = sum(abs(p['shape_diameter_mm'] - p['true_diameter_mm']) < 1e-6 for p in scored)
        lines.append(f'shape right in {shape_ok} of {len(scored)} decisions')
        placed = [abs(p['position_mm'] - p['true_position_mm']) for p in scored if 'true_position_mm' in p]
        if placed:
            lines.append(f'mean position error {sum(placed) / len(placed):.1f} mm of the class centre')
        continuous = [
            abs(p['position_mean_mm'] - p['true_position_mm'])
            for p in scored
            if 'true_position_mm' in p and p.get('position_mean_mm') is not None
        ]
        if continuous:
            lines.append(
                f'mean position error {sum(continuous) / len(continuous):.1f} mm of the continuous '
                'estimate (posterior mean)'
            )
        whisks = sum(p['whisks_used'] for p in decided) / len(decided)
        lines.append(f'mean reaction time {whisks:.1f} whisks')
    return lines


def parse_rows(text: str | None) -> int | None:
    """The ``--rows`` value as an integer (None: not given, the graph's); ValueError (one line) if not allowed.

    The allowed range is the sim node's own rule for ``rows`` (whisker_sim's parameters.yaml).
    """
    if text is None:
        return None
    from whisker_common.parameters import load_rules

    rule = load_rules('whisker_sim', 'sim')['rows']
    try:
        rows = int(text.strip())
    except ValueError:
        rows = None
    if rows is None or rule.check(rows) is not None:
        raise ValueError(f'--rows must be {rule.allowed()} (rows of 4 whiskers on the G1 head), got {text!r}')
    return rows


def _parser() -> argparse.ArgumentParser:
    """The demo's command line (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--object', default='hemicylinder_50', help='object under the sweep')
    parser.add_argument(
        '--rows', default=None, metavar='N', help='rows of 4 whiskers on the G1 head, 1..6 (default: config/demo.yaml)'
    )
    parser.add_argument(
        '--rtf',
        type=float,
        default=None,
        help='real-time factor (<= 0: as fast as possible; default: config/demo.yaml)',
    )
    parser.add_argument('--model', type=Path, default=None, help='histogram model file (.npz)')
    parser.add_argument('--threshold', type=float, default=None, help='free-response posterior threshold')
    parser.add_argument('--out', type=Path, default=None, help='bag directory to create')
    parser.add_argument(
        '--timeout',
        type=float,
        default=None,
        help=f'wall-clock limit of the run [s] (default {TIMEOUT_S:g}, {TIMEOUT_PER_EXTRA_ROW_S:g} more per extra row)',
    )
    parser.add_argument('--no-video', action='store_true', help='do not render the run as a video')
    parser.add_argument(
        '--video-fps', type=float, default=VIDEO_FPS, help=f'video frames per second of sim time ({VIDEO_FPS:g})'
    )
    return parser


def _overrides(args: argparse.Namespace, *, rows: int | None, model: Path, bag: Path, summary_path: Path) -> dict:
    """The demo graph's parameters from the command line: the simulator's object, real-time factor
    and rows, the decision node's model and threshold, the recorder's bag with the run's custom
    data, and the sweep node's summary file. Options not given keep the graph's values."""
    decision = {'model_path': str(model)}
    if args.threshold is not None:
        decision['threshold'] = args.threshold
    sim = {'object': args.object}
    if args.rtf is not None:
        sim['real_time_factor'] = args.rtf
    if rows is not None:
        sim['rows'] = rows
    custom = {'job': 'demo', 'object': args.object, 'model': str(model)}
    if rows is not None:
        custom['rows'] = str(rows)
    return {
        'sim': sim,
        'decision': decision,
        'recorder': {'output': str(bag), 'custom_data': json.dumps(custom)},
        'sweep': {'summary_path': str(summary_path)},
    }


def _print_results(summary: dict, *, bag: Path, summary_path: Path, wall: float) -> bool:
    """Print the run's results: the percepts against the truth (:func:`summarise`), the wall time
    [s], the bag with its topics' message counts and the summary file. False, with one line on
    stderr, when the bag cannot be read."""
    print('[demo] ---------------------------------------------------------------')
    for line in summarise(summary):
        print(f'[demo] {line}')
    print(f'[demo] wall time {wall:.0f} s')
    print(f'[demo] bag:      {bag}')
    try:
        metadata = open_bag(bag).metadata
    except BagError as exc:
        print(f'[demo] the bag cannot be read: {exc}', file=sys.stderr)
        return False
    for topic in sorted(metadata.topics, key=lambda t: t.name):
        print(f'[demo]           {topic.message_count:7d}  {topic.name}  ({topic.type})')
    print(f'[demo] percepts: {summary_path}')
    return True


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        rows = parse_rows(args.rows)
    except ValueError as exc:
        print(f'demo: {exc}', file=sys.stderr)
        return 2

    timeout = args.timeout if args.timeout is not None else TIMEOUT_S + TIMEOUT_PER_EXTRA_ROW_S * ((rows or 1) - 1)
    root = repository_root()
    model = (args.model or reference_model_path()).resolve()
    if not model.is_file():
        print(f'demo: model file not found: {model} (train one with `experiment lepora2012`)', file=sys.stderr)
        return 2
    stamp = dt.datetime.now(dt.timezone.utc).strftime('%Y%m%d-%H%M%S')
    bag = (args.out or root / 'bags' / 'demo' / f'demo_{stamp}').resolve()
    if bag.exists():
        print(f'demo: bag path exists, not overwriting it: {bag}', file=sys.stderr)
        return 2
    bag.parent.mkdir(parents=True, exist_ok=True)
    summary_path = bag.parent / f'{bag.name}_summary.json'
    overrides = _overrides(args, rows=rows, model=model, bag=bag, summary_path=summary_path)
    head = 'G1 head' if rows is None else f'G1 head ({rows} row(s), {4 * rows} whiskers)'
    print(f'[demo] {head} sweeping over {args.object}, whisking at 2 Hz; model {model.name}', flush=True)
    started = time.monotonic()
    with Launcher('demo', overrides=overrides) as launcher:
        code = launcher.wait(duration=timeout)
        timed_out = launcher.failed_required() is None and code == 0
    wall = time.monotonic() - started
    if timed_out:
        print(f'[demo] the sweep did not finish within {timeout:.0f} s of wall time', file=sys.stderr)
        return 1
    if not summary_path.is_file():
        print(f'[demo] the sweep node wrote no summary ({summary_path}); see the node logs above', file=sys.stderr)
        return 1
    summary = json.loads(summary_path.read_text())
    if not _print_results(summary, bag=bag, summary_path=summary_path, wall=wall):
        return 1
    if code == 0 and not args.no_video:
        return render_video(bag, fps=args.video_fps)
    return 0 if code == 0 else code


def render_video(bag: Path, *, fps: float) -> int:
    """Render the recorded run to ``<bag>.mp4`` (printing progress); 0, or 1 if rendering failed.

    Without offscreen OpenGL it prints one line saying why and returns 0: the run itself succeeded.
    """
    from whisker_bringup import bag_video  # chooses MuJoCo's GL backend before importing it
    from whisker_sim import rendering

    ok, why = rendering.gl_available()
    if not ok:
        print(f'[demo] no video: {why}')
        return 0
    print(
        f'[demo] rendering the video ({fps:g} frames per simulated second, {VIDEO_SIZE[0]}x{VIDEO_SIZE[1]}) ...',
        flush=True,
    )
    try:
        result = bag_video.render_bag(
            bag, fps=fps, width=VIDEO_SIZE[0], height=VIDEO_SIZE[1], progress=bag_video.print_progress('[demo] video')
        )
    except (BagError, RuntimeError, ValueError) as exc:
        print(f'[demo] the video could not be rendered: {exc}', file=sys.stderr)
        return 1
    print(
        f'[demo] video:    {result.video} ({result.frames} frames of {result.sim_seconds:.0f} s, '
        f'rendered in {result.wall_seconds:.0f} s)'
    )
    if result.stills:
        print(f'[demo] stills:   {result.stills[0].parent}/ ({len(result.stills)} PNG)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
