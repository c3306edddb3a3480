"""``/diagnostics`` for the stack's nodes, as ``diagnostic_updater`` publishes it.

A node makes one :class:`DiagnosticsPublisher` with a function that returns its current
:class:`Report` s; the publisher sends them as one ``diagnostic_msgs/DiagnosticArray`` on
``/diagnostics`` every ``period`` seconds of wall-clock time (a steady timer, so a paused or
fast simulation still reports), with ``hardware_id`` the node's name, stamped with the node's
clock (simulation time under ``use_sim_time``; the simulator passes its own time). Tools that read
``/diagnostics`` (``rqt_robot_monitor``, Foxglove, ``ros2 topic echo``) show them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from whisker_common.qos import COMMAND

__all__ = ['ERROR', 'OK', 'WARN', 'DiagnosticsPublisher', 'Report']

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
TOPIC = '/diagnostics'


@dataclass(frozen=True)
class Report:
    """One status line: ``name`` (``<node>: <what>``), its level, a message and key values."""

    name: str
    level: bytes
    message: str
    values: Mapping[str, object] = field(default_factory=dict)


def _text(value: object) -> str:
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


class DiagnosticsPublisher:
    """Publishes a node's reports on ``/diagnostics`` every ``period`` seconds (0: never)."""

    def __init__(
        self,
        node: Node,
        report: Callable[[], list[Report]],
        *,
        period: float,
        stamp_ns: Callable[[], int] | None = None,
    ) -> None:
        self._node = node
        self._report = report
        self._stamp_ns = stamp_ns or (lambda: node.get_clock().now().nanoseconds)
        self._pub = node.create_publisher(DiagnosticArray, TOPIC, COMMAND)
        if period > 0:
            node.create_timer(period, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def publish(self) -> None:
        """Publish the current reports now."""
        msg = DiagnosticArray()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self._stamp_ns(), 1_000_000_000)
        hardware = self._node.get_fully_qualified_name()
        for r in self._report():
            msg.status.append(
                DiagnosticStatus(
                    level=r.level,
                    name=r.name,
                    message=r.message,
                    hardware_id=hardware,
                    values=[KeyValue(key=k, value=_text(v)) for k, v in r.values.items()],
                )
            )
        self._pub.publish(msg)
