"""Benchmark: what the Foxglove viewer bridge costs the simulator at full speed, with a viewer connected.

    python bench/bench_viewer.py                  # writes bench/results/viewer.json
    python bench/bench_viewer.py --repeats 9 --window 5.0

The sim node runs as fast as it can (``real_time_factor: 0``, the default model and scene,
the ideal profile, the benchmark whisk of ``whisker_sim.benchmarking``), started paused with
the probe of ``bench_sim.NodeUnderTest`` (``/clock``, and ``whiskers/deflection`` into an
unspun node, as a recorder would take it). Three kinds of window of ``--window`` simulated
seconds (default 10: about a second of wall time at full speed, long against the bridge's 40 ms
takes and the windows' edges) alternate, in a rotating order, ``--repeats`` times:

1. without: the sim node alone;
2. with: the ``viewer_bridge`` started beside it and one Foxglove WebSocket client (this
   process, reading every frame on a thread as a browser would) subscribed to the channels
   the live demo layout (``config/foxglove/live_demo.json``) shows: the scene (the sim then
   builds its markers), the Hall blocks, posterior and percepts;
3. with_all: the same client subscribed to every channel the bridge advertises, the state
   topics too (the sim then also builds ground truth, joint states and arm pose at 100 Hz of
   simulated time, for the bridge to forward 30 of each per simulated second).

The bridge is started before its window (the sim paused) and stopped after it, so the
"without" windows have no bridge process at all.

Real-time factor = simulated seconds per wall second of the window, from the arrival of its
first and last ``/clock`` tick here (as bench_sim). Reported: medians (min-max) of each kind,
with / without as the median of the per-repetition ratios (the windows of a repetition are
seconds apart and share the machine's load), the CPU seconds of the sim and of the bridge per
simulated second, and what the client received. Target: with / without >= 0.9 (the viewer of
the live demo); with_all / without is reported beside it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import sys
import threading
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
OUT_JSON = HERE / 'results' / 'viewer.json'
sys.path.insert(0, str(ROOT / 'test'))
sys.path.insert(0, str(HERE))
from bench_sim import CYCLE_NS, NodeUnderTest  # noqa: E402 - beside this file
from foxglove_client import FoxgloveClient  # noqa: E402 - the test client lives in test/
from ros_harness import NodeProcess, node_command, process_cpu_s, wait_until  # noqa: E402

KINDS = ('without', 'with', 'with_all')
TARGET = 0.9


class WatchedBridge:
    """A viewer_bridge process and one client subscribed to all of its channels, reading on a thread."""

    def __init__(self, node: NodeUnderTest, *, everything: bool) -> None:
        self.proc = NodeProcess(
            node_command('whisker_bringup', 'viewer_bridge', params={'port': 0}), name='viewer_bridge'
        )
        found: list[int] = []

        def port_logged() -> bool:
            match = re.search(r'ws://127\.0\.0\.1:(\d+)', self.proc.output())
            if match:
                found.append(int(match.group(1)))
            return bool(found) or not self.proc.alive()

        if not wait_until(port_logged, timeout=60) or not found:
            raise RuntimeError(f'viewer_bridge did not start:\n{self.proc.output()}')
        self.client = FoxgloveClient(f'ws://127.0.0.1:{found[0]}')
        wanted = {'/viewer/scene', '/viewer/hall', '/sim/ground_truth', '/arm/pose', '/whiskers/joint_states'}
        self.client.wait(lambda: wanted <= set(self.client.channels), timeout=30, what='advertised channels')
        shown = layout_channels('live_demo')
        self.client.subscribe(*sorted(t for t in self.client.channels if everything or t in shown))
        # The bridge takes its ROS subscriptions within 0.1 s; wait until the sim's publishers see them.
        deflection, markers = '/whiskers/deflection', '/whiskers/markers'
        if not wait_until(
            lambda: node.node.count_subscribers(deflection) >= 2 and node.node.count_subscribers(markers) >= 1,
            timeout=30,
        ):
            raise RuntimeError(f'the bridge did not subscribe:\n{self.proc.output()}')
        time.sleep(0.5)
        self._stop = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            self.client.poll(0.05)

    def cpu_s(self) -> float:
        return process_cpu_s(self.proc.pid)

    def close(self) -> dict[str, int]:
        """Stop reading, disconnect, stop the bridge; the messages received per channel."""
        self._stop.set()
        self._reader.join(timeout=5.0)
        counts: dict[str, int] = {}
        for received in self.client.received:
            counts[received.topic] = counts.get(received.topic, 0) + 1
        self.client.close()
        code = self.proc.stop()
        if code not in (0, -2):
            raise RuntimeError(f'viewer_bridge exited with {code}:\n{self.proc.output()}')
        return counts


def layout_channels(name: str) -> set[str]:
    """The channels the panels of a committed layout read (3D topics, plot and message paths)."""
    from whisker_bringup.viewer_layouts import LAYOUTS

    topics: set[str] = set()
    for config in LAYOUTS[name]()['configById'].values():
        topics |= set(config.get('topics', {}))
        topics |= {p['value'].split('.', 1)[0] for p in config.get('paths', [])}
        topics |= {config['topicPath']} if 'topicPath' in config else set()
    return topics


def _stats(values: list[float]) -> dict[str, float]:
    return {'median': float(np.median(values)), 'min': float(np.min(values)), 'max': float(np.max(values))}


def measure(*, repeats: int, window: float) -> dict:
    from whisker_sim.benchmarking import whisk_waypoints
    from whisker_sim.simulator import WhiskerSimulator

    per_window = window + CYCLE_NS * 1e-9 + 0.5
    segments = WhiskerSimulator().segments
    node = NodeUnderTest(segments, whisk_waypoints(len(KINDS) * (repeats + 1) * per_window + 2.0))
    rows: dict[str, list[dict]] = {k: [] for k in KINDS}
    try:

        def one(kind: str) -> dict:
            bridge = WatchedBridge(node, everything=kind == 'with_all') if kind != 'without' else None
            try:
                cpu0 = bridge.cpu_s() if bridge else 0.0
                sim_s, wall_s, sim_cpu_s = node.run(window)
                bridge_cpu_s = bridge.cpu_s() - cpu0 if bridge else 0.0
            finally:
                received = bridge.close() if bridge else {}
            return {
                'sim_s': sim_s,
                'wall_s': wall_s,
                'rtf': sim_s / wall_s,
                'sim_cpu_per_sim_s': sim_cpu_s / sim_s,
                'bridge_cpu_per_sim_s': bridge_cpu_s / sim_s,
                'received': received,
            }

        for kind in KINDS:  # warm-up, not counted
            one(kind)
        for rep in range(repeats):
            for kind in KINDS[rep % len(KINDS) :] + KINDS[: rep % len(KINDS)]:
                rows[kind].append(one(kind))
                print(f'  {rep + 1}/{repeats} {kind:8s} rtf {rows[kind][-1]["rtf"]:.2f}', flush=True)
    finally:
        node.close()

    def ratios(kind: str) -> list[float]:
        return [w['rtf'] / wo['rtf'] for w, wo in zip(rows[kind], rows['without'])]

    def received(kind: str) -> dict[str, float]:
        per_topic: dict[str, list[float]] = {}
        for row in rows[kind]:
            for topic, count in row['received'].items():
                per_topic.setdefault(topic, []).append(count / row['sim_s'])
        return {t: float(np.median(v)) for t, v in sorted(per_topic.items())}

    return {
        'segments': segments,
        'window_sim_seconds': window,
        'repeats': repeats,
        'with_channels': sorted(layout_channels('live_demo')),
        'without_rtf': _stats([r['rtf'] for r in rows['without']]),
        'with_rtf': _stats([r['rtf'] for r in rows['with']]),
        'with_all_rtf': _stats([r['rtf'] for r in rows['with_all']]),
        'with_over_without': _stats(ratios('with')),
        'with_all_over_without': _stats(ratios('with_all')),
        'sim_cpu_s_per_sim_s': {k: _stats([r['sim_cpu_per_sim_s'] for r in rows[k]]) for k in KINDS},
        'bridge_cpu_s_per_sim_s': {k: _stats([r['bridge_cpu_per_sim_s'] for r in rows[k]]) for k in KINDS[1:]},
        'client_messages_per_sim_s': {k: received(k) for k in KINDS[1:]},
        'windows': rows,
    }


def _fmt(stats: dict[str, float]) -> str:
    return f'{stats["median"]:.2f} ({stats["min"]:.2f}-{stats["max"]:.2f})'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeats', type=int, default=7, help='repetitions of each kind of window')
    parser.add_argument(
        '--window', type=float, default=10.0, help='simulated seconds per window (whole whisk cycles: 0.5 s each)'
    )
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.window <= 0 or (args.window * 2.0) % 1:
        parser.error('--repeats must be >= 1 and --window a positive multiple of the 0.5 s whisk cycle')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ['ROS_DOMAIN_ID'] = str(150 + os.getpid() % 80)  # away from the test sessions' 1..100

    import foxglove
    import mujoco

    load_before = os.getloadavg()
    row = measure(repeats=args.repeats, window=args.window)
    result = {
        'benchmark': 'viewer',
        'machine': platform.platform(),
        'cpus': os.cpu_count(),
        'load_average_before': load_before,
        'load_average_after': os.getloadavg(),
        'python': platform.python_version(),
        'mujoco': mujoco.__version__,
        'foxglove_sdk': getattr(foxglove, '__version__', None) or _distribution_version('foxglove-sdk'),
        'scene': 'g1, 1 row of 4 whiskers, hemicylinder_50, head at home, ideal profile, benchmark whisk at 2 Hz',
        'sim': 'real_time_factor 0 (as fast as possible)',
        'viewer': (
            'viewer_bridge defaults; one client reading every frame, subscribed to the live demo '
            "layout's channels (with) or to every advertised channel (with_all)"
        ),
        'statistics': 'median (min-max) over alternating windows; with / without per repetition',
        **row,
        'target': {'with_over_without': TARGET},
        'meets_target': row['with_over_without']['median'] >= TARGET,
    }
    OUT_JSON.parent.mkdir(parents=True, exist_ok=True)
    OUT_JSON.write_text(json.dumps(result, indent=1) + '\n')
    print(
        f'sim rtf without the bridge {_fmt(row["without_rtf"])}; with the bridge and a live-demo viewer '
        f'{_fmt(row["with_rtf"])}, with / without {_fmt(row["with_over_without"])} '
        f'(target >= {TARGET}: {"met" if result["meets_target"] else "NOT met"}); viewer of every channel '
        f'{_fmt(row["with_all_rtf"])}, with_all / without {_fmt(row["with_all_over_without"])}; bridge CPU '
        f'{row["bridge_cpu_s_per_sim_s"]["with"]["median"]:.3f} / '
        f'{row["bridge_cpu_s_per_sim_s"]["with_all"]["median"]:.3f} s per simulated s'
    )
    print(f'wrote {OUT_JSON}')
    return 0


def _distribution_version(name: str) -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return None


if __name__ == '__main__':
    sys.exit(main())
