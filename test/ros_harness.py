"""Harness for topic-level tests: real node processes, real DDS topics.

* :class:`NodeProcess` starts one node executable exactly as ``ros2 run <pkg> <exe>`` would
  find it (``<prefix>/lib/<pkg>/<exe>`` of the prefix whose ament index lists the package,
  :func:`whisker_common.package_files.package_executable`), as its own process
  group, with parameters given as a dict or a parameters file; its output goes to a log file
  that is printed when a test fails.
* :class:`Graph` owns every process a test starts and always stops them (SIGINT, then
  SIGTERM, then SIGKILL), also when the test fails or times out.
* :class:`Probe` is an rclpy node inside the test process, spun on a background thread, that
  subscribes to topics, waits until they carry data and collects messages with a deadline.
"""

from __future__ import annotations

import os
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from whisker_bringup.launcher import param_argument
from whisker_common.launcher_link import child_environment
from whisker_common.package_files import package_executable

STOP_GRACE_S = 8.0


def project_typestore() -> Any:
    """The project's one rosbags typestore (ROS 2 Jazzy and every whisker_interfaces message, from
    the installed ``.msg`` files): the tests read the bags with rosbags' reader, not the project's."""
    from whisker_common.typestore import typestore

    return typestore()


def node_command(
    package: str,
    executable: str,
    *,
    name: str | None = None,
    params: dict[str, Any] | None = None,
    params_file: str | os.PathLike[str] | None = None,
    remaps: dict[str, str] | None = None,
    args: Iterable[str] = (),
) -> list[str]:
    """The command line ``ros2 run <package> <executable> [args] --ros-args ...`` executes."""
    cmd = [str(package_executable(package, executable)), *args, '--ros-args']
    if name:
        cmd += ['-r', f'__node:={name}']
    if params_file is not None:
        cmd += ['--params-file', str(params_file)]
    for key, value in (params or {}).items():
        cmd += ['-p', param_argument(key, value)]
    for src, dst in (remaps or {}).items():
        cmd += ['-r', f'{src}:={dst}']
    return cmd


def wait_until(predicate: Callable[[], bool], *, timeout: float, poll: float = 0.01) -> bool:
    """Poll ``predicate`` until it holds (True) or ``timeout`` seconds pass (False)."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(poll)
    return True


def diagnostics_report(probe: Any, node: Any, name: str) -> dict[str, str]:
    """The key values of the latest ``/diagnostics`` status ``name`` of ``node`` ({} before the first).

    ``probe`` must subscribe to ``/diagnostics`` (DiagnosticArray) first."""
    for array in reversed(probe.messages('/diagnostics')):
        for status in array.status:
            if status.hardware_id == f'/{node.name}' and status.name == name:
                return {kv.key: kv.value for kv in status.values}
    return {}


def process_cpu_s(pid: int) -> float:
    """CPU seconds used so far by every thread of process ``pid`` (nanosecond schedstat)."""
    total = 0
    for task in Path(f'/proc/{pid}/task').iterdir():
        try:
            total += int((task / 'schedstat').read_text().split()[0])
        except (FileNotFoundError, ProcessLookupError):
            pass  # a thread that just ended
    return total * 1e-9


class NodeProcess:
    """One command (normally a node executable) running as its own process group."""

    def __init__(
        self,
        cmd: list[str],
        *,
        name: str,
        env: dict[str, str] | None = None,
        log_dir: str | os.PathLike[str] | None = None,
    ) -> None:
        self.name = name
        self.cmd = cmd
        log_dir = Path(log_dir or tempfile.mkdtemp(prefix='whisker-test-'))
        self.log_path = log_dir / f'{self.name}.log'
        self._log = self.log_path.open('wb')
        self.process = subprocess.Popen(
            cmd,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=child_environment(env),  # ends with this process, also on SIGKILL
            start_new_session=True,
        )

    @property
    def pid(self) -> int:
        return self.process.pid

    def alive(self) -> bool:
        return self.process.poll() is None

    def output(self) -> str:
        """Everything the process printed so far (also after it was stopped)."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')

    def send(self, sig: int) -> None:
        if self.alive():
            try:
                os.killpg(self.process.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self, *, grace_s: float = STOP_GRACE_S) -> int:
        """Stop the process group: SIGINT, then SIGTERM, then SIGKILL. Return the exit code."""
        for sig, wait in ((signal.SIGINT, grace_s), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            if not self.alive():
                break
            self.send(sig)
            try:
                self.process.wait(timeout=wait)
            except subprocess.TimeoutExpired:
                continue
        # Reap anything left in the group (a node's own children).
        try:
            os.killpg(self.process.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        self._log.close()
        return self.process.returncode if self.process.returncode is not None else -9


class Graph:
    """Every node process of one test; stops them all on ``stop()`` or leaving the ``with``."""

    def __init__(self, log_dir: str | os.PathLike[str] | None = None) -> None:
        self.log_dir = Path(log_dir or tempfile.mkdtemp(prefix='whisker-graph-'))
        self.nodes: list[NodeProcess] = []

    def start(self, package: str, executable: str, *, env: dict[str, str] | None = None, **kwargs: Any) -> NodeProcess:
        """Start ``ros2 run package executable`` with ``node_command`` options (params, remaps...)."""
        cmd = node_command(package, executable, **kwargs)
        return self.start_command(kwargs.get('name') or executable, cmd, env=env)

    def start_command(self, name: str, cmd: list[str], *, env: dict[str, str] | None = None) -> NodeProcess:
        """Start any command as a tracked process (a helper script, a launcher)."""
        node = NodeProcess(cmd, name=name, env=env, log_dir=self.log_dir)
        self.nodes.append(node)
        return node

    def stop(self) -> None:
        for node in reversed(self.nodes):
            node.stop()

    def logs(self) -> str:
        return '\n'.join(f'----- {n.name} ({" ".join(n.cmd)}) -----\n{n.output()}' for n in self.nodes)

    def __enter__(self) -> Graph:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


class Probe:
    """An rclpy node in the test process that subscribes, waits and collects.

    It is spun by a single-threaded executor on its own thread (its callbacks only store
    messages): rclpy's multi-threaded executor kept a whole core busy here, which slowed every
    other process of a test on a 2-core machine.
    """

    def __init__(self, name: str = 'test_probe', *, use_sim_time: bool = False) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(
            name,
            context=self.context,
            parameter_overrides=[Parameter('use_sim_time', value=use_sim_time)],
        )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._lock = threading.Lock()
        self._messages: dict[str, list[Any]] = {}
        self._clients: dict[tuple[type, str], Any] = {}
        self._stamps: dict[str, list[float]] = {}
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - shutdown races end the loop
                if not self.context.ok():
                    return
                raise

    def subscribe(self, topic: str, msg_type: type, qos: Any = None) -> Any:
        """Collect every message on ``topic`` from now on; the rclpy subscription (for its
        ``get_publisher_count()``)."""
        if qos is None:
            from whisker_common.qos import SENSOR_STREAM as qos
        with self._lock:
            self._messages.setdefault(topic, [])
            self._stamps.setdefault(topic, [])

        def callback(msg: Any, topic: str = topic) -> None:
            with self._lock:
                self._messages[topic].append(msg)
                self._stamps[topic].append(time.monotonic())

        return self.node.create_subscription(msg_type, topic, callback, qos)

    def messages(self, topic: str) -> list[Any]:
        with self._lock:
            return list(self._messages.get(topic, []))

    def clear(self, topic: str | None = None) -> None:
        with self._lock:
            for key in [topic] if topic else list(self._messages):
                self._messages[key].clear()
                self._stamps[key].clear()

    def wait_for(
        self,
        topic: str,
        *,
        count: int = 1,
        timeout: float = 30.0,
        predicate: Callable[[list[Any]], bool] | None = None,
        graph: Graph | None = None,
    ) -> list[Any]:
        """Wait until ``topic`` has ``count`` messages (or ``predicate`` holds); return them.

        Raises TimeoutError naming the topic and what arrived; with ``graph`` the nodes'
        logs are included, and a node that died is reported at once.
        """
        deadline = time.monotonic() + timeout
        while True:
            msgs = self.messages(topic)
            if predicate(msgs) if predicate else len(msgs) >= count:
                return msgs
            if graph is not None:
                dead = [n for n in graph.nodes if not n.alive()]
                if dead:
                    raise RuntimeError(
                        f'node {dead[0].name} exited with {dead[0].process.returncode} '
                        f'while waiting for {topic}\n{graph.logs()}'
                    )
            if time.monotonic() > deadline:
                logs = f'\n{graph.logs()}' if graph is not None else ''
                raise TimeoutError(f'{topic}: {len(msgs)} messages after {timeout:.0f} s{logs}')
            time.sleep(0.02)

    def call(self, srv_type: type, name: str, request: Any, *, timeout: float = 20.0) -> Any:
        """Call a service and return its response (TimeoutError if it does not answer).

        One client per service is kept for the probe's life: a new client's first request can
        wait for the server to match its response reader (a DDS heartbeat, about 3 s here), so
        later calls reuse the matched one."""
        key = (srv_type, name)
        client = self._clients.get(key)
        if client is None:
            client = self._clients[key] = self.node.create_client(srv_type, name)
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f'service {name} not available after {timeout} s')
        future = client.call_async(request)
        deadline = time.monotonic() + timeout
        while not future.done():
            if time.monotonic() > deadline:
                raise TimeoutError(f'service {name} did not answer in {timeout} s')
            time.sleep(0.01)
        return future.result()

    def wait_until_taken(self, node: str, queued: int = 1, *, timeout: float = 20.0) -> None:
        """Return once ``node`` has taken ``queued`` messages already acknowledged on each of its topics.

        For a node spun by rclpy's single-threaded executor (``run_node``'s default): in each
        wait it serves every ready subscription (one message each) before its services, so each
        answered request to its parameter service (every rclpy node has one), sent after the
        previous answer, is one more round in which each non-empty subscription queue gave up a
        message. Use it after ``publisher.wait_for_all_acked()`` where a node's callbacks have
        no visible effect to wait for (messages it ignores, a clock tick it only stores).
        """
        from rcl_interfaces.srv import GetParameters

        client = self.node.create_client(GetParameters, f'{node}/get_parameters')
        try:
            deadline = time.monotonic() + timeout
            if not client.wait_for_service(timeout_sec=timeout):
                raise TimeoutError(f'{node}/get_parameters not available after {timeout} s')
            for _ in range(queued):
                answered = threading.Event()
                client.call_async(GetParameters.Request()).add_done_callback(lambda _, done=answered: done.set())
                if not answered.wait(max(0.0, deadline - time.monotonic())):
                    raise TimeoutError(f'{node}/get_parameters did not answer within {timeout} s')
        finally:
            self.node.destroy_client(client)

    def publisher(self, msg_type: type, topic: str, qos: Any = None, *, matched: bool = False) -> Any:
        """A publisher on ``topic`` (COMMAND QoS unless given). With ``matched``, return it only once
        discovery has matched it to a subscription: under a volatile QoS a message published before
        the match is dropped, so a test that publishes at once waits for the match first."""
        if qos is None:
            from whisker_common.qos import COMMAND as qos
        pub = self.node.create_publisher(msg_type, topic, qos)
        if matched:
            matches = wait_until(lambda: pub.get_subscription_count() >= 1, timeout=30)
            assert matches, f'{topic}: no subscription matched'
        return pub

    def close(self) -> None:
        try:
            self.executor.shutdown(timeout_sec=1.0)
        finally:
            self.node.destroy_node()
            self._rclpy.try_shutdown(context=self.context)
            self._thread.join(timeout=2.0)
