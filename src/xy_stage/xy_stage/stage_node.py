"""The ``xy_stage`` node: controller of the XY positioning robot.

Subscribes ``xy_stage/pose`` (the measured pole position) and ``xy_stage/retract``
(geometry_msgs/PointStamped: retract to ``point`` at the top speed, the latency counted from
``header.stamp``, the time of the contact that triggered it); serves the action
``xy_stage/move_to``; publishes ``xy_stage/command`` (StageSetpoint, one per duty cycle) and
``xy_stage/state`` (StageState, one per duty cycle).

The controller logic is :class:`xy_stage.controller.StageController`; this node feeds it the
simulation time carried by the pose stamps, so it behaves the same at any real-time factor.
A goal the stage cannot execute (outside the range, too fast, NaN) is accepted and at once
aborted with the reason in ``result.reason`` (an action rejection cannot carry a reason).
Pose feedback is depth 1: when the node falls behind it works on the newest pose, and the duty
cycles in between are skipped; each such gap is logged as a warning
(:class:`xy_stage.feedback.FeedbackGapMonitor`).

Everything runs on one executor thread: a goal's execute callback is a coroutine that awaits
the future the pose callback completes when the controller reports the goal finished, and the
pose callback also sends the feedback and passes cancel requests on. (A multi-threaded
executor, needed for blocking execute callbacks, kept a whole core busy even with no goal,
and the starved processes around it fell behind the simulation.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from geometry_msgs.msg import PointStamped, PoseStamped
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.task import Future

from whisker_common.node_parameters import declare_parameters
from whisker_common.qos import COMMAND, CONTROL_FEEDBACK, SENSOR_STREAM
from whisker_common.runtime import ManagedNode, run_node
from whisker_common.stamps import seconds
from whisker_interfaces.action import MoveTo
from whisker_interfaces.msg import StageSetpoint, StageState
from xy_stage.controller import GoalState, StageController, StageGoal
from xy_stage.feedback import FeedbackGapMonitor
from xy_stage.limits import GoalRejected, load_stage_limits


@dataclass
class _GoalInFlight:
    """A move_to goal the controller executes, and the future its execute callback awaits."""

    handle: ServerGoalHandle
    goal: StageGoal
    finished: Future = field(default_factory=Future)
    cancel_sent: bool = False
    last_feedback_tick: int = -1


class XYStageNode(ManagedNode):
    """Thin ROS wrapper around :class:`StageController`."""

    def __init__(self) -> None:
        super().__init__('xy_stage')
        params = declare_parameters(self, 'xy_stage', 'xy_stage')
        self.limits = load_stage_limits()
        self.feedback_every = max(1, int(params['feedback_every']))
        self.controller = StageController(
            self.limits,
            duty_cycle=float(params['duty_cycle']),
            latency=float(params['command_latency']),
            settle_timeout=float(params['settle_timeout']),
        )
        self._now: float | None = None
        self._feedback = FeedbackGapMonitor()
        self._ticks = 0
        self._in_flight: dict[int, _GoalInFlight] = {}
        self._cmd_pub = self.create_publisher(StageSetpoint, 'xy_stage/command', COMMAND)
        self._state_pub = self.create_publisher(StageState, 'xy_stage/state', SENSOR_STREAM)
        self.create_subscription(PoseStamped, 'xy_stage/pose', self._on_pose, CONTROL_FEEDBACK)
        self.create_subscription(PointStamped, 'xy_stage/retract', self._on_retract, COMMAND)
        self._action = ActionServer(
            self,
            MoveTo,
            'xy_stage/move_to',
            self._execute,
            goal_callback=lambda _goal: GoalResponse.ACCEPT,
            cancel_callback=lambda _handle: CancelResponse.ACCEPT,
        )
        lim = self.limits
        self.get_logger().info(
            f'stage range x [{lim.x_range[0] * 1e3:.0f}, {lim.x_range[1] * 1e3:.0f}] mm, '
            f'y [{lim.y_range[0] * 1e3:.0f}, {lim.y_range[1] * 1e3:.0f}] mm, {lim.max_speed * 1e3:.0f} mm/s, '
            f'{lim.max_accel:.2f} m/s^2; duty cycle {self.controller.duty_cycle * 1e3:.1f} ms, '
            f'latency {self.controller.latency * 1e3:.0f} ms'
        )

    # ------------------------------------------------------------------ topics
    def _on_pose(self, msg: PoseStamped) -> None:
        now = seconds(msg.header.stamp)
        aborted = []
        if self._now is not None and now < self._now - 1e-9:
            self.get_logger().warn(
                f'sim time went back ({self._now:.3f} -> {now:.3f} s, a reset): '
                'goals aborted, holding the measured position'
            )
            self.controller.measure(msg.pose.position.x, msg.pose.position.y)
            aborted = self.controller.abort_all('the simulation was reset', stamp=now)
        self._now = now
        gap = self._feedback.observe(now)
        if gap is not None:
            self.get_logger().warning(
                f'fell behind the simulation: {gap.missed} pose message(s) between {gap.after:.3f} and '
                f'{gap.before:.3f} s never processed, their duty cycles skipped '
                f'({self._feedback.missed_total} missed since start)',
                throttle_duration_sec=2.0,
            )
        self.controller.measure(msg.pose.position.x, msg.pose.position.y)
        self._pass_on_cancel_requests()
        setpoint, finished = self.controller.tick(now)
        if setpoint.t == now:  # a new duty cycle
            self._ticks += 1
            cmd = StageSetpoint()
            cmd.header.stamp = msg.header.stamp
            cmd.header.frame_id = msg.header.frame_id
            cmd.x, cmd.y, cmd.vx, cmd.vy = setpoint.x, setpoint.y, setpoint.vx, setpoint.vy
            self._cmd_pub.publish(cmd)
            self._state_pub.publish(self._state_msg(msg.header))
            self._send_feedback()
        for goal in aborted + finished:
            flight = self._in_flight.pop(goal.goal_id, None)
            if flight is not None and not flight.finished.done():
                flight.finished.set_result(goal)

    def _pass_on_cancel_requests(self) -> None:
        now = self._now
        assert now is not None  # called from _on_pose, after it stored the pose's time
        for flight in self._in_flight.values():
            if flight.handle.is_cancel_requested and not flight.cancel_sent and not flight.goal.done:
                self.controller.cancel(flight.goal.goal_id, stamp=now)
                flight.cancel_sent = True

    def _send_feedback(self) -> None:
        measured = self.controller.measured
        if measured is None:
            return
        for flight in self._in_flight.values():
            if self._ticks - flight.last_feedback_tick < self.feedback_every or flight.goal.done:
                continue
            flight.last_feedback_tick = self._ticks
            fb = MoveTo.Feedback()
            fb.x, fb.y = float(measured[0]), float(measured[1])
            fb.distance_remaining = float(math.hypot(measured[0] - flight.goal.x, measured[1] - flight.goal.y))
            flight.handle.publish_feedback(fb)

    def _state_msg(self, header) -> StageState:
        """The stage state after a duty cycle, stamped and framed as the pose it acted on."""
        now = self._now
        assert now is not None  # called from _on_pose, after it stored the pose's time
        c = self.controller
        p, v = c.commanded(now)
        target = c.target()
        measured = c.measured
        assert measured is not None  # _on_pose measured the pose before the tick
        msg = StageState()
        msg.header.stamp = header.stamp
        msg.header.frame_id = header.frame_id
        msg.state = int(c.mode(now))
        msg.x, msg.y = float(measured[0]), float(measured[1])
        msg.setpoint_x, msg.setpoint_y = float(p[0]), float(p[1])
        msg.target_x, msg.target_y = float(target[0]), float(target[1])
        msg.vx, msg.vy = float(v[0]), float(v[1])
        return msg

    def _on_retract(self, msg: PointStamped) -> None:
        try:
            goal = self.controller.retract(msg.point.x, msg.point.y, stamp=seconds(msg.header.stamp))
        except GoalRejected as exc:
            self.get_logger().warn(f'retraction ignored: {exc}')
            return
        self.get_logger().info(
            f'retraction to ({goal.x * 1e3:.1f}, {goal.y * 1e3:.1f}) mm at '
            f'{goal.start_time:.3f} s (goal {goal.goal_id})'
        )

    # ------------------------------------------------------------------ action
    async def _execute(self, handle: ServerGoalHandle) -> MoveTo.Result:
        req = handle.request
        try:
            stamp = self._now if self._now is not None else 0.0
            goal = self.controller.submit(req.x, req.y, req.speed, stamp=stamp)
        except GoalRejected as exc:
            self.get_logger().warn(f'move_to goal rejected: {exc}')
            handle.abort()
            return self._result(False, f'rejected: {exc}', self.controller.measured)
        flight = _GoalInFlight(handle, goal)
        self._in_flight[goal.goal_id] = flight
        goal = await flight.finished
        if goal.state is GoalState.REACHED:
            handle.succeed()
            return self._result(True, '', goal.final_position)
        if goal.state is GoalState.CANCELLED:
            handle.canceled()
        else:
            handle.abort()
        return self._result(False, goal.reason or 'aborted', goal.final_position or self.controller.measured)

    @staticmethod
    def _result(reached: bool, reason: str, position) -> MoveTo.Result:
        res = MoveTo.Result()
        res.reached, res.reason = reached, reason
        if position is not None:
            res.x, res.y = float(position[0]), float(position[1])
        return res


def main(args: list[str] | None = None) -> int:
    return run_node(XYStageNode, name='xy_stage', args=args)


if __name__ == '__main__':
    raise SystemExit(main())
