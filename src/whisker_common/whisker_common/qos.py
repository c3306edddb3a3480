"""The named QoS profiles of the whisker stack, defined once for every package.

* ``SENSOR_STREAM``: whisker data and other high-rate streams. Reliable, keep-last, deep
  enough that a subscriber or recorder that falls behind for a couple of seconds loses
  nothing of a 1 kHz stream.
* ``COMMAND``: commands and events (arm targets, stage setpoints, whisk trajectories, contact
  and whisk-cycle events, percepts). Reliable, keep-last, moderate depth.
* ``CONTROL_FEEDBACK``: the measurement a controller closes its loop on (the stage pose for
  the stage controller, the stage state for the MI controller). Reliable, keep-last, depth 1:
  a controller that falls behind acts on the newest measurement instead of working through
  a queue of stale ones, each turned into a setpoint that reaches the plant late.
* ``LATCHED``: configuration and scene state a late joiner must still get. Reliable,
  transient-local, depth 1.
* ``CLOCK``: ``/clock``, as rosgraph expects it (best effort would drop ticks in a recording,
  so it is reliable here; subscribers with the default clock QoS still match).
* ``VIEWER``: what a live viewer takes (the Foxglove bridge). Best effort, keep-last 1000 (a
  second of messages of the sim at full speed, for a viewer that takes its queue in batches):
  a viewer that falls behind loses samples instead of holding a reliable publisher back, and
  it matches reliable publishers.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

SENSOR_STREAM_DEPTH = 5000


def _keep_last(
    depth: int,
    *,
    reliability: ReliabilityPolicy = ReliabilityPolicy.RELIABLE,
    durability: DurabilityPolicy = DurabilityPolicy.VOLATILE,
) -> QoSProfile:
    """A keep-last profile of ``depth`` (reliable and volatile unless told otherwise): every profile
    of the stack keeps the last messages, so each one below is only what sets it apart."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability, durability=durability)


SENSOR_STREAM = _keep_last(SENSOR_STREAM_DEPTH)

COMMAND = _keep_last(100)

CONTROL_FEEDBACK = _keep_last(1)

LATCHED = _keep_last(1, durability=DurabilityPolicy.TRANSIENT_LOCAL)

CLOCK = _keep_last(SENSOR_STREAM_DEPTH)

VIEWER = _keep_last(1000, reliability=ReliabilityPolicy.BEST_EFFORT)
