"""Time stamps: ``builtin_interfaces`` Time/Duration <-> integer nanoseconds or seconds, written once.

Every node and tool of the stack keeps times as integer nanoseconds (simulation time on the
graph's ``/clock``) and converts only at a message's edge, here. Reading a stamp needs no ROS
(rosbags' messages have the same fields), so the ROS-free bag readers use it too; only
:func:`time_msg` makes a ROS message.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from builtin_interfaces.msg import Time

__all__ = ['NS_PER_S', 'seconds', 'set_time', 'time_from_seconds', 'time_msg', 'time_ns']

NS_PER_S = 1_000_000_000


def time_ns(stamp: Any) -> int:
    """Nanoseconds of a builtin_interfaces/Time or Duration (anything with ``sec``, ``nanosec``)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def time_msg(ns: int) -> Time:
    """builtin_interfaces/Time of ``ns`` nanoseconds."""
    from builtin_interfaces.msg import Time

    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def set_time(stamp: Any, ns: int) -> None:
    """Set a Time (or Duration) field in place to ``ns`` nanoseconds."""
    stamp.sec, stamp.nanosec = divmod(int(ns), NS_PER_S)


def seconds(stamp: Any) -> float:
    """Seconds of a Time or Duration, as a float."""
    return int(stamp.sec) + int(stamp.nanosec) * 1e-9


def time_from_seconds(t: float) -> Time:
    """builtin_interfaces/Time of ``t`` seconds (rounded to the nanosecond)."""
    return time_msg(round(t * NS_PER_S))
