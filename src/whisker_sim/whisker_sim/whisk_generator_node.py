"""The ``whisk_generator`` node: the whisking pattern generator (a central pattern generator).

Driven by ``/clock`` (the simulator's or a player's), so it behaves the same at any real-time
factor: on every tick it advances a :class:`whisker_sim.whisk_pattern.WhiskPattern`, publishes
``whisk/trajectory`` (one whisk cycle ahead, in simulation time) and ``whisk/cycle`` events
(EVENT_CYCLE_START, EVENT_PROTRACTION_END, EVENT_CYCLE_END). In ``contact_modulated`` mode a
``mi/contact`` onset during protraction ends the protraction at once and a revised trajectory is
published (minimal impingement). A clock that jumps backwards (simulation reset) restarts the
cycles at index 0.

Parameters ``frequency``, ``amplitude``, ``setpoint``, ``protraction_fraction`` and ``mode``
change at run time (from the next cycle not yet planned; mode at once). ``use_sim_time`` is
true unless set otherwise.
"""

from __future__ import annotations

from typing import Any

from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory

from whisker_common.node_parameters import declare_parameters
from whisker_common.qos import CLOCK, COMMAND
from whisker_common.runtime import ConfigurationError, ManagedNode, run_node
from whisker_common.stamps import time_ns
from whisker_interfaces.msg import ContactEvent, WhiskCycle
from whisker_sim.config import load_robot_config
from whisker_sim.messages import cycle_message, trajectory_message
from whisker_sim.whisk_pattern import NS_PER_S, Trajectory, WhiskEvent, WhiskParameters, WhiskPattern

PACKAGE = 'whisker_sim'
SHAPE_PARAMETERS = ('frequency', 'amplitude', 'setpoint', 'protraction_fraction')


class WhiskGeneratorNode(ManagedNode):
    """ROS 2 wrapper of :class:`WhiskPattern`; see the module docstring."""

    def __init__(self) -> None:
        super().__init__('whisk_generator')
        # Simulation time unless the user says otherwise (the node's logic follows /clock either way).
        if 'use_sim_time' not in self._parameter_overrides:
            self.set_parameters([Parameter('use_sim_time', value=True)])
        p = declare_parameters(self, PACKAGE, 'whisk_generator', on_set=self._on_set_parameters)
        lo, hi = load_robot_config().g1_rig.whisking.angle_range
        self._angle_range = (float(lo), float(hi))
        try:
            shape = self._shape(p)
        except ValueError as exc:
            raise ConfigurationError(f'whisk_generator: {exc}') from None
        self._pattern = WhiskPattern(
            shape,
            mode=p['mode'],
            point_period_ns=round(p['trajectory_point_period'] * NS_PER_S),
            start_delay_ns=round(p['start_delay'] * NS_PER_S),
        )
        self._traj_pub = self.create_publisher(JointTrajectory, 'whisk/trajectory', COMMAND)
        self._cycle_pub = self.create_publisher(WhiskCycle, 'whisk/cycle', COMMAND)
        self.create_subscription(Clock, '/clock', self._on_clock, CLOCK)
        self.create_subscription(ContactEvent, 'mi/contact', self._on_contact, COMMAND)
        params = self._pattern.params
        self.get_logger().info(
            f"mode '{self._pattern.mode}', {params.frequency:g} Hz, amplitude {params.amplitude:g} rad, "
            f'setpoint {params.setpoint:g} rad; waiting for /clock'
        )

    def _shape(self, values: dict) -> WhiskParameters:
        """The whisk shape of ``values``; ValueError unless its angles lie in the actuators' range."""
        shape = WhiskParameters(**{name: float(values[name]) for name in SHAPE_PARAMETERS})
        lo, hi = self._angle_range
        if shape.retracted_angle < lo - 1e-12 or shape.protracted_angle > hi + 1e-12:
            raise ValueError(
                f'setpoint {shape.setpoint:g} rad +- amplitude/2 ({0.5 * shape.amplitude:g} rad) leaves the whisking '
                f'range [{lo:g}, {hi:g}] rad of robot.yaml g1_rig.whisking.angle_range'
            )
        return shape

    def _publish(self, events: list[WhiskEvent], trajectories: list[Trajectory]) -> None:
        for traj in trajectories:
            self._traj_pub.publish(trajectory_message(traj))
        for event in events:
            self._cycle_pub.publish(cycle_message(event))

    def _on_clock(self, msg: Clock) -> None:
        self._publish(*self._pattern.update(time_ns(msg.clock)))

    def _on_contact(self, msg: ContactEvent) -> None:
        if msg.kind != ContactEvent.KIND_ONSET:
            return
        events, trajectories = self._pattern.contact(time_ns(msg.onset))
        if events:
            self.get_logger().debug(
                f"protraction of cycle {events[0].cycle.index} ended by a contact of '{msg.whisker_name}'"
            )
        self._publish(events, trajectories)

    def _on_set_parameters(self, values: dict[str, Any]) -> str | None:
        """Shape parameters apply from the next cycle not yet planned, ``mode`` at once."""
        current = {name: getattr(self._pattern.params, name) for name in SHAPE_PARAMETERS}
        current.update({k: v for k, v in values.items() if k in SHAPE_PARAMETERS})
        shape = self._shape(current)  # ValueError: rejected with its reason
        if 'mode' in values:
            self._pattern.set_mode(values['mode'])
        self._pattern.set_parameters(shape)
        return None


def main(args: list[str] | None = None) -> int:
    return run_node(WhiskGeneratorNode, name='whisk_generator', args=args)


if __name__ == '__main__':
    raise SystemExit(main())
