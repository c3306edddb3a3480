"""Benchmark of the sim node against raw MuJoCo stepping of the same model, like for like.

    python bench/bench_sim.py                 # writes bench/results/sim.json and sim.md
    python bench/bench_sim.py --segments 20 --repeats 7 --window 1.0
    python bench/bench_sim.py --cases 6x10 --merge   # one case; the file's other rows are kept

For each case ``ROWSxN`` (default 1x10, 1x20, 1x40: the default G1 scene, one row of 4
whiskers, at whisker discretisations N = 10, 20, 40; and 6x10, the full head of 24 whiskers at
N = 10), hemicylinder_50, head at home (the whiskers of row 0 touch the object every whisk), all
simulating the same motion from the same settled start: a 2 Hz raised-cosine whisk from 0 to
0.3 rad given as one list of way-points (``whisker_sim.benchmarking.whisk_waypoints``):

1. raw: ``benchmarking.RawLoop``, bare ``mujoco.mj_step`` calls, nothing else: the ceiling;
2. core: ``benchmarking.CoreLoop``, ``step_samples`` in blocks of ``samples_per_message``
   (Hall model included, no ROS);
3. node: the ``sim`` executable at ``real_time_factor: 0`` (started paused; the way-points
   arrive as one ``whisk/trajectory`` before it runs), with a subscriber here on ``/clock``
   and ``whiskers/deflection``; unthrottled, it steps ``unthrottled_messages_per_batch``
   messages' worth per physics call;
4. node, all topics: the same with subscribers on joint states, arm pose, ground truth and
   markers too (the node builds those messages only for topics somebody subscribes to).

The machine is shared and its load changes by the second, so the four are interleaved: each
repetition measures one window of ``--window`` simulated seconds (whole whisk cycles) of
each, in a rotating order, the node resumed for its window and paused again (sim/set_pause)
so that nothing else of ours runs meanwhile. Reported: medians over ``--repeats`` repetitions,
the spread (min..max), and node / raw as the median of the per-repetition ratios (the raw
and node windows of a repetition are seconds apart, so they share the machine's load).

Real-time factor = simulated seconds per wall second. The node's wall time is taken from the
arrival here of the ``/clock`` ticks that open and close its window. CPU real-time factor =
simulated seconds per CPU second: of the stepping thread for raw and core, of the whole node
process (every thread: rclpy, DDS) for the node; it shows the work done, independent of how
much of a core the machine's load left us. The probe takes only ``/clock``, serialized (no
deserialisation in Python); the data subscriptions sit in a node no executor spins, so that
the measuring process costs the machine as little as possible.

Targets: node >= 0.9 x raw, raw >= 2 for the default model, and for the full head (24
whiskers, N = 10) a node real-time factor >= 1. The JSON records the machine and its load
average, per row too (``--merge`` keeps rows of earlier runs, each with its own).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import struct
import sys
import threading
import time
from pathlib import Path

import mujoco
import numpy as np

from whisker_sim.benchmarking import WHISK_FREQUENCY, WHISK_PEAK, CoreLoop, RawLoop, whisk_waypoints

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
OUT_JSON = HERE / 'results' / 'sim.json'
OUT_MD = HERE / 'results' / 'sim.md'
sys.path.insert(0, str(ROOT / 'test'))
from ros_harness import process_cpu_s  # noqa: E402 - the harness lives in test/

CYCLE_NS = round(1e9 / WHISK_FREQUENCY)
KINDS = ('raw', 'core', 'node', 'node_all')
DEFAULT_CASES = ('1x10', '1x20', '1x40', '6x10')
FULL_HEAD = (6, 10)  # (rows, N) of the full-head case and its real-time target
FULL_HEAD_NODE_RTF = 1.0


def parse_case(text: str) -> tuple[int, int]:
    """``'6x10'`` -> (rows, segments); ValueError if malformed or out of range."""
    rows, sep, segments = text.lower().partition('x')
    if not sep or not rows.isdigit() or not segments.isdigit() or not 1 <= int(rows) <= 6 or int(segments) < 2:
        raise ValueError(f'case {text!r} is not ROWSxN with ROWS in 1..6 and N >= 2 (e.g. 6x10)')
    return int(rows), int(segments)


class NodeUnderTest:
    """The sim node process, a probe node here, and the window measurement."""

    def __init__(self, segments: int, waypoints: tuple[np.ndarray, np.ndarray], rows: int = 1) -> None:
        import rclpy
        from builtin_interfaces.msg import Duration
        from ros_harness import NodeProcess, node_command
        from rosgraph_msgs.msg import Clock
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

        from whisker_common.qos import CLOCK, COMMAND, SENSOR_STREAM
        from whisker_interfaces.msg import WhiskerDeflection
        from whisker_interfaces.srv import SetPause

        self._rclpy = rclpy
        self._lock = threading.Lock()
        self._clock_ns = -1
        self._marks: dict[int, tuple[float, float]] = {}
        self._wanted: set[int] = set()
        self._done = threading.Event()
        self._extra: list = []
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_sim_probe', context=self.context)
        self.node.create_subscription(Clock, '/clock', self._on_clock, CLOCK, raw=True)
        # The data subscriptions live in a node no executor spins: DDS still delivers every
        # message into their (keep-last) histories, so the sim node does all the work of
        # publishing to a matched reliable reader, but this process spends no Python on them.
        self.sink = rclpy.create_node('bench_sim_sink', context=self.context)
        self.sink.create_subscription(WhiskerDeflection, 'whiskers/deflection', lambda _: None, SENSOR_STREAM, raw=True)
        self._pause = self.node.create_client(SetPause, 'sim/set_pause')
        self._SetPause = SetPause
        trajectory_pub = self.node.create_publisher(JointTrajectory, 'whisk/trajectory', COMMAND)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._spin = threading.Thread(target=self.executor.spin, daemon=True)
        self._spin.start()
        # The ideal profile: the node steps the very model and whisk the raw and core loops step
        # (the realistic default varies the model and jitters the whisk).
        self.proc = NodeProcess(
            node_command(
                'whisker_sim',
                'sim',
                params={
                    'real_time_factor': 0.0,
                    'rows': rows,
                    'segments': segments,
                    'start_paused': True,
                    'variability_profile': 'ideal',
                },
            ),
            name='sim',
        )
        if not self._pause.wait_for_service(timeout_sec=120.0):
            raise RuntimeError(f'sim node offers no sim/set_pause:\n{self.proc.output()}')
        deadline = time.monotonic() + 30.0
        while trajectory_pub.get_subscription_count() < 1:
            if time.monotonic() > deadline:
                raise RuntimeError('sim node does not subscribe to whisk/trajectory')
            time.sleep(0.05)
        times, angles = waypoints
        msg = JointTrajectory(joint_names=['whisk'])  # zero stamp: from now (t = 0, paused)
        msg.points = [
            JointTrajectoryPoint(positions=[a], time_from_start=Duration(sec=t // 10**9, nanosec=t % 10**9))
            for t, a in zip(times.tolist(), angles.tolist())
        ]
        trajectory_pub.publish(msg)
        time.sleep(1.0)  # reliable delivery; applied while paused, at t = 0
        self.end_ns = int(times[-1])

    def _on_clock(self, data: bytes) -> None:
        ns = struct.unpack_from('<iI', data, 4)  # CDR header, then sec, nanosec
        ns = ns[0] * 1_000_000_000 + ns[1]
        wall = time.perf_counter()
        with self._lock:
            self._clock_ns = ns
            for mark in [m for m in self._wanted if ns >= m]:
                self._marks[mark] = (wall, process_cpu_s(self.proc.pid))
                self._wanted.discard(mark)
            if not self._wanted:
                self._done.set()

    def _set_pause(self, pause: bool) -> None:
        future = self._pause.call_async(self._SetPause.Request(pause=pause))
        deadline = time.monotonic() + 30.0
        while not future.done():
            if time.monotonic() > deadline or not self.proc.alive():
                raise RuntimeError(f'sim/set_pause({pause}) got no answer:\n{self.proc.output()}')
            time.sleep(0.002)

    def subscribe_everything(self, on: bool) -> None:
        """Subscribe (or stop) to every ancillary topic, then give discovery time to tell the node."""
        from geometry_msgs.msg import PoseStamped
        from sensor_msgs.msg import JointState
        from visualization_msgs.msg import MarkerArray

        from whisker_common.qos import LATCHED, SENSOR_STREAM
        from whisker_interfaces.msg import GroundTruth

        if on and not self._extra:
            self._extra = [
                self.sink.create_subscription(t, topic, lambda _: None, qos, raw=True)
                for t, topic, qos in (
                    (JointState, 'whiskers/joint_states', SENSOR_STREAM),
                    (PoseStamped, 'arm/pose', SENSOR_STREAM),
                    (GroundTruth, 'sim/ground_truth', SENSOR_STREAM),
                    (MarkerArray, 'whiskers/markers', LATCHED),
                )
            ]
        elif not on and self._extra:
            for sub in self._extra:
                self.sink.destroy_subscription(sub)
            self._extra = []
        time.sleep(1.0)

    def run(self, sim_seconds: float) -> tuple[float, float, float]:
        """Resume, time the next whole-cycle window of ``sim_seconds``, pause.

        Returns (simulated s, wall s, node CPU s)."""
        with self._lock:
            now = max(self._clock_ns, 0)
            start = (now // CYCLE_NS + 1) * CYCLE_NS
            end = start + round(sim_seconds * 1e9)
            if end > self.end_ns:
                raise RuntimeError('the benchmark whisk trajectory is too short for the windows asked')
            self._marks.clear()
            self._wanted = {start, end}
            self._done.clear()
        self._set_pause(False)
        if not self._done.wait(timeout=600.0):
            raise RuntimeError(f'sim node did not reach t = {end * 1e-9:.3f} s:\n{self.proc.output()}')
        self._set_pause(True)
        (w0, c0), (w1, c1) = self._marks[start], self._marks[end]
        return (end - start) * 1e-9, w1 - w0, c1 - c0

    def close(self) -> None:
        self.proc.stop()
        self.executor.shutdown(timeout_sec=2.0)
        self.sink.destroy_node()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


def _stats(values: list[float]) -> dict[str, float]:
    return {'median': float(np.median(values)), 'min': float(np.min(values)), 'max': float(np.max(values))}


def measure(segments: int, *, repeats: int, window: float, batch: int, rows: int = 1) -> dict:
    """Interleaved raw / core / node / node-all-topics windows for one case (rows, N)."""
    # Each window starts on the next whisk-cycle boundary (at most one cycle is skipped) and the
    # node runs on a little while its pause request travels; two node kinds share its timeline.
    per_window = window + CYCLE_NS * 1e-9 + 0.5
    waypoints = whisk_waypoints(2 * (repeats + 1) * per_window + 2.0)
    load_before = os.getloadavg()
    raw = RawLoop(segments, waypoints, rows=rows)
    core = CoreLoop(segments, waypoints, block=batch, rows=rows)
    period = raw.sim.sample_period
    cycle_samples = round(CYCLE_NS * 1e-9 / period)
    window_samples = round(window / period)

    def loop_window(loop: RawLoop | CoreLoop) -> tuple[float, float, float]:
        done = loop.sample if isinstance(loop, RawLoop) else loop.sim.sample_index
        loop.run((done // cycle_samples + 1) * cycle_samples - done)  # to the next cycle start
        wall, cpu = loop.run(window_samples)
        return window_samples * period, wall, cpu

    node = NodeUnderTest(segments, waypoints, rows)
    samples: dict[str, list[tuple[float, float, float]]] = {k: [] for k in KINDS}
    try:
        everything = False

        def one(kind: str) -> tuple[float, float, float]:
            nonlocal everything
            if kind == 'raw':
                return loop_window(raw)
            if kind == 'core':
                return loop_window(core)
            if everything != (kind == 'node_all'):
                everything = kind == 'node_all'
                node.subscribe_everything(everything)
            return node.run(window)

        for kind in KINDS:  # warm-up: one window of each, not counted
            one(kind)
        for rep in range(repeats):
            order = KINDS[rep % len(KINDS) :] + KINDS[: rep % len(KINDS)]
            for kind in order:
                samples[kind].append(one(kind))
    finally:
        node.close()
    row: dict = {
        'rows': rows,
        'whiskers': len(raw.sim.whisker_names),
        'segments': segments,
        'dofs': int(raw.sim.model.nv),
        'timestep': raw.sim.timestep,
        'window_sim_seconds': window,
        'repeats': repeats,
        'load_average_before': load_before,
        'load_average_after': os.getloadavg(),
        'measured': time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime()),
    }
    for kind, values in samples.items():
        row[f'{kind}_rtf'] = _stats([s / w for s, w, _ in values])
        row[f'{kind}_cpu_rtf'] = _stats([s / c for s, _, c in values])
    raw_values = samples['raw']
    for kind in ('core', 'node', 'node_all'):
        row[f'{kind}_over_raw'] = _stats(
            [(s / w) / (rs / rw) for (s, w, _), (rs, rw, _) in zip(samples[kind], raw_values)]
        )
        row[f'{kind}_cpu_over_raw'] = _stats(
            [(s / c) / (rs / rc) for (s, _, c), (rs, _, rc) in zip(samples[kind], raw_values)]
        )
    # What the node adds per message, in CPU: (node CPU - raw CPU) per simulated second / messages per s.
    messages_per_s = 1.0 / (batch * period)
    raw_cpu_per_s = float(np.median([c / s for s, _, c in raw_values]))
    row['raw_cpu_us_per_sample'] = raw_cpu_per_s * period * 1e6
    for kind in ('node', 'node_all'):
        cpu_per_s = float(np.median([c / s for s, _, c in samples[kind]]))
        row[f'{kind}_extra_cpu_us_per_message'] = (cpu_per_s - raw_cpu_per_s) / messages_per_s * 1e6
    return row


def _fmt(stats: dict[str, float]) -> str:
    return f'{stats["median"]:.2f} ({stats["min"]:.2f}-{stats["max"]:.2f})'


def _case(row: dict) -> tuple[int, int]:
    return int(row.get('rows', 1)), int(row['segments'])


def merged_rows(measured: list[dict], previous: dict | None) -> list[dict]:
    """``measured`` and the rows of an earlier result whose cases were not measured now (each
    keeps its own load average: the earlier run's where it recorded none per row), sorted by case."""
    rows = {_case(r): r for r in measured}
    for old in (previous or {}).get('rows', []):
        if _case(old) not in rows:
            old = {'rows': 1, 'whiskers': 4, **old}
            for key in ('load_average_before', 'load_average_after'):
                old.setdefault(key, previous.get(key))
            rows[_case(old)] = old
    return [rows[k] for k in sorted(rows)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument(
        '--cases',
        nargs='+',
        default=list(DEFAULT_CASES),
        metavar='ROWSxN',
        help=f'G1 rows of 4 whiskers x segments per whisker (default {" ".join(DEFAULT_CASES)})',
    )
    parser.add_argument('--segments', type=int, nargs='+', default=None, help='one-row cases only: 1xN for each N')
    parser.add_argument('--repeats', type=int, default=5, help='interleaved repetitions per case')
    parser.add_argument(
        '--window',
        type=float,
        default=1.0,
        help='simulated seconds per measurement window (whole whisk cycles: 0.5 s each)',
    )
    parser.add_argument(
        '--merge', action='store_true', help='keep the rows of the cases not measured now from the existing sim.json'
    )
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.window <= 0 or (args.window * WHISK_FREQUENCY) % 1:
        parser.error('--repeats must be >= 1 and --window a positive multiple of the 0.5 s whisk cycle')
    try:
        cases = [(1, n) for n in args.segments] if args.segments else [parse_case(c) for c in args.cases]
    except ValueError as exc:
        parser.error(str(exc))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ['ROS_DOMAIN_ID'] = str(150 + os.getpid() % 80)  # away from the test sessions' 1..100

    from whisker_common.package_files import load_defaults
    from whisker_sim.simulator import WhiskerSimulator

    sim_defaults = load_defaults('whisker_sim', 'sim')
    batch = int(sim_defaults['samples_per_message'])
    previous = json.loads(OUT_JSON.read_text()) if args.merge and OUT_JSON.is_file() else None
    load_before = os.getloadavg()
    measured = []
    for n_rows, n in cases:
        row = measure(n, repeats=args.repeats, window=args.window, batch=batch, rows=n_rows)
        measured.append(row)
        print(
            f'{n_rows}x{n:<3d} raw {_fmt(row["raw_rtf"])}  core {_fmt(row["core_rtf"])}  '
            f'node {_fmt(row["node_rtf"])}  all topics {_fmt(row["node_all_rtf"])}  '
            f'node/raw {_fmt(row["node_over_raw"])}  all/raw {_fmt(row["node_all_over_raw"])}  '
            f'node/raw CPU {_fmt(row["node_cpu_over_raw"])}',
            flush=True,
        )
    rows = merged_rows(measured, previous)
    default_case = (1, WhiskerSimulator().segments)
    default = next((r for r in rows if _case(r) == default_case), None)
    full_head = next((r for r in rows if _case(r) == FULL_HEAD), None)
    meets = {
        'node_over_raw': all(r['node_over_raw']['median'] >= 0.9 for r in rows),
        'node_all_over_raw': all(r['node_all_over_raw']['median'] >= 0.9 for r in rows),
    }
    if default is not None:
        meets['default_raw_rtf'] = default['raw_rtf']['median'] >= 2.0
    if full_head is not None:
        meets['full_head_node_rtf'] = full_head['node_rtf']['median'] >= FULL_HEAD_NODE_RTF
    result = {
        'benchmark': 'sim',
        'machine': platform.platform(),
        'cpus': os.cpu_count(),
        'load_average_before': load_before,
        'load_average_after': os.getloadavg(),
        'python': platform.python_version(),
        'mujoco': mujoco.__version__,
        'scene': (
            f'g1, rows of 4 whiskers (1, or 6 for the full head), hemicylinder_50, head at home, '
            f'whisking at {WHISK_FREQUENCY:g} Hz from 0 to {WHISK_PEAK:g} rad'
        ),
        'samples_per_message': batch,
        'unthrottled_messages_per_batch': int(sim_defaults['unthrottled_messages_per_batch']),
        'statistics': 'median (min-max) over interleaved repetitions; ratios per repetition',
        'measured_now': [f'{r}x{n}' for r, n in cases],
        'rows': rows,
        'targets': {'node_over_raw': 0.9, 'default_raw_rtf': 2.0, 'full_head_node_rtf': FULL_HEAD_NODE_RTF},
        'meets_targets': meets,
    }
    OUT_JSON.parent.mkdir(parents=True, exist_ok=True)
    OUT_JSON.write_text(json.dumps(result, indent=1) + '\n')
    write_markdown(result)
    print(f'wrote {OUT_JSON} and {OUT_MD}')
    return 0


def _load(row: dict) -> str:
    before, after = row.get('load_average_before'), row.get('load_average_after')
    return '?' if before is None or after is None else f'{before[0]:.2f} / {after[0]:.2f}'


def write_markdown(result: dict) -> None:
    rows = result['rows']
    lines = [
        '# sim node vs raw MuJoCo stepping (real-time factor, higher is faster)',
        '',
        f'{result["machine"]}, {result["cpus"]} CPUs, load average '
        f'{result["load_average_before"][0]:.2f} before, {result["load_average_after"][0]:.2f} after '
        f"(this run: {', '.join(result.get('measured_now', []))}; each row's own in the last table); "
        f'MuJoCo {result["mujoco"]}; '
        f'{result["scene"]}; {result["samples_per_message"]} samples per message, up to '
        f'{result["unthrottled_messages_per_batch"]} messages per physics call (the node runs '
        'unthrottled).',
        '',
        'Median (min-max) of interleaved windows (count and length per row below); node / raw is the '
        'median of the per-window ratios. node: subscriber on /clock and whiskers/deflection; all '
        'topics: also joint states, arm pose, ground truth and markers.',
        '',
        '## Wall clock',
        '',
        '| whiskers | N | DoFs | raw mj_step | core step_samples | sim node | node / raw | node, all topics '
        '| all topics / raw |',
        '|---|---|---|---|---|---|---|---|---|',
    ]
    for r in rows:
        lines.append(
            f'| {r["whiskers"]} | {r["segments"]} | {r["dofs"]} | {_fmt(r["raw_rtf"])} | {_fmt(r["core_rtf"])} | '
            f'{_fmt(r["node_rtf"])} | {_fmt(r["node_over_raw"])} | {_fmt(r["node_all_rtf"])} | '
            f'{_fmt(r["node_all_over_raw"])} |'
        )
    lines += [
        '',
        '## CPU time (simulated s per CPU s: stepping thread for raw and core, whole node process for the node)',
        '',
        '| whiskers | N | raw CPU us / sample | raw | core | node | node / raw | all topics / raw '
        '| node extra CPU us / message | all topics: us / message |',
        '|---|---|---|---|---|---|---|---|---|---|',
    ]
    for r in rows:
        lines.append(
            f'| {r["whiskers"]} | {r["segments"]} | {r["raw_cpu_us_per_sample"]:.0f} | {_fmt(r["raw_cpu_rtf"])} | '
            f'{_fmt(r["core_cpu_rtf"])} | {_fmt(r["node_cpu_rtf"])} | '
            f'{_fmt(r["node_cpu_over_raw"])} | '
            f'{_fmt(r["node_all_cpu_over_raw"])} | {r["node_extra_cpu_us_per_message"]:.0f} | '
            f'{r["node_all_extra_cpu_us_per_message"]:.0f} |'
        )
    lines += [
        '',
        '## Runs',
        '',
        '| whiskers | N | windows | measured | load average (1 min) before / after |',
        '|---|---|---|---|---|',
    ]
    for r in rows:
        lines.append(
            f'| {r["whiskers"]} | {r["segments"]} | {r["repeats"]} x {r["window_sim_seconds"]:g} s | '
            f'{r.get("measured", "earlier run")} | {_load(r)} |'
        )
    met = {key: 'met' if value else 'NOT met' for key, value in result['meets_targets'].items()}
    targets = [f'node / raw >= 0.9 ({met["node_over_raw"]}; all topics: {met["node_all_over_raw"]})']
    if 'default_raw_rtf' in met:
        targets.append(f'default model raw >= 2 ({met["default_raw_rtf"]})')
    if 'full_head_node_rtf' in met:
        targets.append(f'full head (24 whiskers, N = 10) sim node >= 1 x real time ({met["full_head_node_rtf"]})')
    lines += ['', f'Targets: {", ".join(targets)}.', '']
    OUT_MD.write_text('\n'.join(lines))


if __name__ == '__main__':
    sys.exit(main())
