"""Start a node graph as separate processes, the way ``ros2 launch`` would, without launch.

For the pip-based setup, where ``launch``/``launch_ros`` are not installable. Each node of the
graph (``config/graphs.yaml``) is started from its ``lib/<pkg>/<executable>`` with the graph's
parameters file; their output is printed line by line prefixed with ``[node]``; Ctrl-C,
SIGTERM, the end of ``--duration`` or the exit of a required node stop every node (SIGINT,
then SIGTERM, then SIGKILL of its process group), so nothing is left running.

    launcher demo
    launcher demo --set sim.real_time_factor=2.0 --duration 30
    launcher demo --viewer            # and the Foxglove viewer bridge on ws://127.0.0.1:8765
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, TextIO

import yaml

from whisker_bringup.graph import GraphSpec, NodeSpec, available_graphs, load_graph, with_viewer
from whisker_common.launcher_link import child_environment, end_with_launcher
from whisker_common.package_files import package_executable

STOP_SEQUENCE = ((signal.SIGINT, 10.0), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0))


def parse_overrides(items: Iterable[str]) -> dict[str, dict[str, Any]]:
    """``node.param=value`` strings (value in YAML syntax) -> ``{node: {param: value}}``."""
    result: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, value = item.partition('=')
        node, dot, param = key.partition('.')
        if not sep or not dot or not node or not param:
            raise ValueError(f'override {item!r} is not of the form node.param=value')
        result.setdefault(node, {})[param] = yaml.safe_load(value)
    return result


def param_argument(key: str, value: Any) -> str:
    """``key:=value`` for ``--ros-args -p``, the value in YAML syntax as rcl parses it."""
    text = yaml.safe_dump(value, default_flow_style=True).strip()
    return f'{key}:={text.removesuffix(chr(10) + "...").strip()}'


def node_command(
    spec: NodeSpec, params_files: Sequence[Path], overrides: dict[str, Any], extra_ros_args: Sequence[str]
) -> list[str]:
    cmd = [
        str(package_executable(spec.package, spec.executable)),
        *spec.arguments,
        '--ros-args',
        '-r',
        f'__node:={spec.name}',
    ]
    for path in params_files:
        cmd += ['--params-file', str(path)]
    for key, value in overrides.items():
        cmd += ['-p', param_argument(key, value)]
    return [*cmd, *extra_ros_args]


class RunningNode:
    """One started node: its process (own process group) and the thread printing its output."""

    def __init__(self, spec: NodeSpec, cmd: list[str], out: TextIO, lock: threading.Lock) -> None:
        self.spec = spec
        self.cmd = cmd
        self.process = subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=child_environment(),
            start_new_session=True,
            text=True,
            bufsize=1,
        )
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._pump, args=(out, lock), daemon=True)
        self._thread.start()

    def _pump(self, out: TextIO, lock: threading.Lock) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.lines.append(line)
            with lock:
                out.write(f'[{self.spec.name}] {line}')
                out.flush()

    def alive(self) -> bool:
        return self.process.poll() is None

    def signal(self, sig: int) -> None:
        try:
            os.killpg(self.process.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass

    def join_output(self, timeout: float = 2.0) -> None:
        self._thread.join(timeout)


class Launcher:
    """A running graph. Use as a context manager; leaving it stops every node."""

    def __init__(
        self,
        graph: GraphSpec | str,
        *,
        params_files: Sequence[Path] = (),
        overrides: dict[str, dict[str, Any]] | None = None,
        ros_args: Sequence[str] = (),
        out: TextIO = sys.stdout,
        only: Iterable[str] | None = None,
        viewer: bool = False,
    ) -> None:
        self.graph = load_graph(graph) if isinstance(graph, str) else graph
        if viewer:  # the Foxglove viewer bridge beside the graph's nodes
            self.graph = with_viewer(self.graph)
        self.params_files = [self.graph.params_file, *params_files]
        self.overrides = overrides or {}
        unknown = set(self.overrides) - {n.name for n in self.graph.nodes}
        if unknown:
            raise ValueError(f'overrides name nodes not in graph {self.graph.name!r}: {sorted(unknown)}')
        self.ros_args = list(ros_args)
        self.out = out
        self.only = set(only) if only is not None else None
        self.nodes: list[RunningNode] = []
        self._lock = threading.Lock()

    def start(self) -> Launcher:
        for spec in self.graph.nodes:
            if self.only is not None and spec.name not in self.only:
                continue
            cmd = node_command(spec, self.params_files, self.overrides.get(spec.name, {}), self.ros_args)
            self.nodes.append(RunningNode(spec, cmd, self.out, self._lock))
        return self

    def node(self, name: str) -> RunningNode:
        for node in self.nodes:
            if node.spec.name == name:
                return node
        raise KeyError(name)

    def failed_required(self) -> RunningNode | None:
        """A required node that has exited (its exit ends the job), if any."""
        for node in self.nodes:
            if node.spec.required and not node.alive():
                return node
        return None

    def wait(self, *, duration: float | None = None, poll: float = 0.1) -> int:
        """Block until a required node exits, ``duration`` passes, or a node dies; return an exit code."""
        deadline = None if duration is None else time.monotonic() + duration
        while True:
            done = self.failed_required()
            if done is not None:
                return done.process.returncode or 0
            crashed = [n for n in self.nodes if not n.alive() and not n.spec.required]
            if crashed:
                node = crashed[0]
                self._say(f'node {node.spec.name} exited with code {node.process.returncode}; stopping the graph')
                return node.process.returncode or 1
            if deadline is not None and time.monotonic() >= deadline:
                return 0
            time.sleep(poll)

    def stop(self) -> None:
        """Stop every node: SIGINT, then SIGTERM, then SIGKILL of each process group."""
        for sig, grace in STOP_SEQUENCE:
            alive = [n for n in self.nodes if n.alive()]
            if not alive:
                break
            for node in alive:
                node.signal(sig)
            deadline = time.monotonic() + grace
            while time.monotonic() < deadline and any(n.alive() for n in alive):
                time.sleep(0.05)
        for node in self.nodes:
            node.signal(signal.SIGKILL)  # a node's own leftover children
            try:
                node.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                pass
            node.join_output()

    def _say(self, text: str) -> None:
        with self._lock:
            self.out.write(f'[launcher] {text}\n')
            self.out.flush()

    def __enter__(self) -> Launcher:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def main(argv: Sequence[str] | None = None) -> int:
    end_with_launcher()  # started by a harness: end with it, stopping the graph
    parser = argparse.ArgumentParser(description='Start a node graph of config/graphs.yaml as processes.')
    parser.add_argument('graph', help=f'graph name ({", ".join(available_graphs())})')
    parser.add_argument(
        '--params-file',
        action='append',
        type=Path,
        default=[],
        help="extra parameters file(s), applied after the graph's own",
    )
    parser.add_argument(
        '--set', action='append', default=[], metavar='NODE.PARAM=VALUE', help='override one parameter of one node'
    )
    parser.add_argument('--duration', type=float, default=None, help='stop after this many wall seconds')
    parser.add_argument(
        '--only', action='append', default=None, metavar='NODE', help='start only these nodes of the graph'
    )
    parser.add_argument(
        '--viewer',
        action='store_true',
        help='also start the Foxglove viewer bridge (viewer_bridge, ws://127.0.0.1:8765)',
    )
    args, ros_args = parser.parse_known_args(argv)
    if ros_args and ros_args[0] == '--ros-args':
        ros_args = ros_args[1:]
    try:
        launcher = Launcher(
            args.graph,
            params_files=args.params_file,
            overrides=parse_overrides(args.set),
            ros_args=ros_args,
            only=args.only,
            viewer=args.viewer,
        )
    except (KeyError, ValueError, FileNotFoundError) as exc:
        print(f'launcher: {exc}', file=sys.stderr)
        return 2

    stop = threading.Event()

    def on_signal(signum: int, _frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    code = 0
    with launcher:
        launcher._say(
            f'started {len(launcher.nodes)} nodes of graph {launcher.graph.name!r}: '
            + ', '.join(n.spec.name for n in launcher.nodes)
        )
        deadline = None if args.duration is None else time.monotonic() + args.duration
        while not stop.is_set():
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            if remaining == 0.0:
                break
            code = launcher.wait(duration=min(0.2, remaining) if remaining is not None else 0.2)
            if launcher.failed_required() or any(not n.alive() for n in launcher.nodes):
                break
        launcher._say('stopping')
    return code


if __name__ == '__main__':
    sys.exit(main())
