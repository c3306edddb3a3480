"""What the perception nodes share: deflection-stream buffering, time stamps, fatal errors, ``main``.

Both nodes (``decision`` and ``template_classifier``) buffer ``whiskers/deflection`` by sample
time (:class:`DeflectionBuffer`), stop with exit code 1 on a :class:`FatalError` (a bad model or
template file, a stream with other whiskers) and otherwise spin until shutdown (:func:`run`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import rclpy
from builtin_interfaces.msg import Time
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from whisker_perception.segmentation import SampleBuffer, sample_times_ns, unpack_samples
from whisker_sim.launcher_link import end_with_launcher


class FatalError(RuntimeError):
    """A condition under which the node must stop (bad model or template file, wrong whiskers)."""


def stamp_ns(stamp: Any) -> int:
    """A builtin_interfaces/Time as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_time(t_ns: int) -> Time:
    return Time(sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))


class DeflectionBuffer(SampleBuffer):
    """A :class:`SampleBuffer` fed with ``WhiskerDeflection`` messages; remembers the sample period."""

    def __init__(self) -> None:
        super().__init__()
        self.period_ns = 1_000_000

    def append_message(self, msg: Any) -> None:
        """Append a message's samples at their sample times; ValueError (buffer unchanged) if malformed."""
        n = int(msg.num_samples)
        names = tuple(msg.whisker_names)
        times = sample_times_ns(stamp_ns(msg.header.stamp), float(msg.sample_period), n)
        self.append(names, times, unpack_samples(msg.hall_x, msg.hall_y, len(names), n))
        self.period_ns = round(float(msg.sample_period) * 1e9)


def spin_until_fatal(node: Node) -> int:
    """Spin ``node`` until shutdown (0) or until it reports a fatal error in ``node.fatal`` (1)."""
    while rclpy.ok() and node.fatal is None:
        rclpy.spin_once(node, timeout_sec=0.1)
    return 0 if node.fatal is None else 1


def run(make_node: Callable[[], Node], name: str, args: list[str] | None = None) -> None:
    """The nodes' ``main``: create, spin until shutdown or a fatal error; exit code 1 on the latter."""
    end_with_launcher()
    rclpy.init(args=args)
    code = 0
    node = None
    try:
        node = make_node()
        code = spin_until_fatal(node)
    except FatalError as exc:
        rclpy.logging.get_logger(name).fatal(str(exc))
        code = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if code:
        raise SystemExit(code)
