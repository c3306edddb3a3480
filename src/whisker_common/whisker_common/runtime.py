"""The one ``main()`` of every node: bounded spinning, one signal policy, exit codes, parent death.

Every executable of the stack runs its node through :func:`run_node`:

* **Bounded spinning.** The executor spins in steps of at most :data:`SPIN_PERIOD_S`, so the
  main thread sees a signal, its parent's death or the node's own request to end within that
  time, whatever the node is waiting for.
* **Signals.** The first SIGINT or SIGTERM starts a clean shutdown: the spin loop ends, the
  node's :meth:`ManagedNode.on_shutdown` runs (a recorder closes its bag), the node is destroyed
  and rclpy shut down. Further signals (a terminal's Ctrl-C reaches the whole process group and
  ``ros2 launch`` sends its own SIGINT after it) are noted and otherwise ignored until that
  cleanup is done. rclpy's own signal handlers are not installed, so no KeyboardInterrupt can
  land inside the cleanup.
* **Exit codes.** 0: a clean end (also after a signal); 1: a runtime failure
  (:class:`FatalError`, or an unexpected exception, logged with its traceback); 2: bad
  configuration (:class:`ConfigurationError`: one line on stderr naming the parameter or file,
  the value and what is allowed, no traceback).
* **The parent.** A node ends with the process that started it, however it was started
  (``ros2 run``, ``ros2 launch``, the project's launcher, a test): the loop watches the parent
  process id and shuts down when the node is re-parented (its parent died, even by SIGKILL).
  The project's launcher also arms the kernel's parent-death signal
  (:mod:`whisker_common.launcher_link`).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import traceback
from collections.abc import Callable
from types import FrameType

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from whisker_common.launcher_link import end_with_launcher

__all__ = [
    'EXIT_CONFIGURATION',
    'EXIT_FAILURE',
    'EXIT_OK',
    'ConfigurationError',
    'FatalError',
    'ManagedNode',
    'ShutdownRequest',
    'run_node',
    'one_line',
]

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_CONFIGURATION = 2
#: Longest time [s] the main thread spends in the executor before it looks at signals, the parent
#: process and the node's own request to end.
SPIN_PERIOD_S = 0.1


class ConfigurationError(ValueError):
    """A start parameter or file is not allowed: exit code 2 after one line naming it."""


class FatalError(RuntimeError):
    """The node cannot go on (a broken stream, an unusable file at run time): exit code 1."""


def one_line(text: str) -> str:
    """``text`` on one line (a YAML parser's error spans several): its stripped lines joined by ' | '."""
    return ' | '.join(line.strip() for line in str(text).splitlines() if line.strip())


class ShutdownRequest:
    """Why the node should end, set once from a signal handler, a thread or the node itself."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.code = EXIT_OK
        self.reason = ''

    def set(self, code: int = EXIT_OK, reason: str = '') -> None:
        """Ask for the end with ``code``; the first request wins."""
        if not self._event.is_set():
            self.code, self.reason = code, reason
            self._event.set()

    @property
    def is_set(self) -> bool:
        return self._event.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        return self._event.wait(timeout)


class ManagedNode(Node):
    """A node run by :func:`run_node`: it can end itself and clean up before it is destroyed.

    Subclasses override :meth:`on_start` (start threads once the node is fully built) and
    :meth:`on_shutdown` (stop threads, close files; called once, with signals held off), and
    call :meth:`request_exit` to end the run (from any thread).
    """

    def __init__(self, node_name: str, **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.exit_request = ShutdownRequest()

    def request_exit(self, code: int = EXIT_OK, reason: str = '') -> None:
        """End the run with exit ``code`` (0: done, 1: failure); ``reason`` is logged."""
        self.exit_request.set(code, reason)

    def on_start(self) -> None:
        """Called once after construction, before spinning."""

    def on_shutdown(self) -> None:
        """Called once when the run ends, before the node is destroyed."""


class _SignalPolicy:
    """SIGINT/SIGTERM: the first requests the shutdown, later ones are noted and ignored."""

    def __init__(self, name: str, request: ShutdownRequest) -> None:
        self._name = name
        self._request = request
        self.received: list[str] = []
        self.cleaning_up = False

    def install(self) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        self.received.append(name)
        if len(self.received) == 1 and not self.cleaning_up:
            self._request.set(EXIT_OK, f'{name} received')
        elif len(self.received) == 2:
            print(
                f'[{self._name}] {name} during shutdown: ignored until the cleanup is done', file=sys.stderr, flush=True
            )


def _configuration_line(name: str, exc: BaseException) -> None:
    """``[name] error: <message>`` on stderr (the message's own leading ``name:`` dropped)."""
    text = one_line(str(exc))
    if text.startswith(f'{name}: '):
        text = text[len(name) + 2 :]
    print(f'[{name}] error: {text}', file=sys.stderr, flush=True)


def run_node(
    make_node: Callable[[], Node],
    *,
    name: str,
    args: list[str] | None = None,
    executor: Callable[[], Executor] = SingleThreadedExecutor,
) -> int:
    """Build the node with ``make_node``, spin it until the run ends; the exit code.

    ``name`` labels messages printed before the node exists. ``executor`` makes the executor
    (a multi-threaded one for nodes whose callbacks wait on each other).
    """
    end_with_launcher()
    parent = os.getppid()
    request = ShutdownRequest()
    policy = _SignalPolicy(name, request)
    policy.install()
    node: Node | None = None
    code = EXIT_OK
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = make_node()
        own = node.exit_request if isinstance(node, ManagedNode) else None
        if isinstance(node, ManagedNode) and not request.is_set:
            node.on_start()
        spinner = executor()
        spinner.add_node(node)
        while not request.is_set and rclpy.ok():
            if own is not None and own.is_set:
                request.set(own.code, own.reason)
                break
            if os.getppid() != parent:
                request.set(EXIT_OK, f'parent process {parent} ended')
                break
            spinner.spin_once(timeout_sec=SPIN_PERIOD_S)
        code = request.code
        if request.reason and node is not None:
            log = node.get_logger()
            (log.error if code else log.info)(f'shutting down: {request.reason}')
    except ConfigurationError as exc:
        _configuration_line(name, exc)
        code = EXIT_CONFIGURATION
    except FatalError as exc:
        rclpy.logging.get_logger(name).fatal(one_line(str(exc)))
        code = EXIT_FAILURE
    except (KeyboardInterrupt, ExternalShutdownException):
        code = request.code
    except Exception:  # noqa: BLE001 - a bug: logged in full, the node still cleans up
        rclpy.logging.get_logger(name).fatal(f'unexpected error:\n{traceback.format_exc()}')
        code = EXIT_FAILURE
    finally:
        policy.cleaning_up = True
        if node is not None:
            if isinstance(node, ManagedNode):
                try:
                    node.on_shutdown()
                except Exception:  # noqa: BLE001 - the rest of the cleanup must still run
                    rclpy.logging.get_logger(name).error(f'cleanup failed:\n{traceback.format_exc()}')
                    code = code or EXIT_FAILURE
            node.destroy_node()
        rclpy.try_shutdown()
        # The process is exiting: a signal from now on (the second Ctrl-C of a terminal under
        # ros2 launch, say) would meet the interpreter's teardown, which restores the default
        # handlers, and end the process by the signal instead of with the run's exit code.
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
    return code
