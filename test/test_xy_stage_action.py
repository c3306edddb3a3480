"""The xy_stage node's move_to action over real DDS, against a kinematic stand-in for the sim.

The stand-in (in this test process) publishes xy_stage/pose stamped with its own simulated
time, 10 ms per message, and follows xy_stage/command exactly (position + feed-forward
velocity), so these tests check the node's protocol without MuJoCo.
"""

from __future__ import annotations

import math
import re
import threading
import time

import pytest
from geometry_msgs.msg import PoseStamped
from ros_harness import wait_until

from whisker_interfaces.action import MoveTo
from whisker_interfaces.msg import StageSetpoint, StageState
from xy_stage.action_client import ThreadSafeActionClient

pytestmark = pytest.mark.timeout(180)


class KinematicStage:
    """Publishes xy_stage/pose every 10 ms of simulated time; follows xy_stage/command exactly.

    It runs in lock-step with the controller (one setpoint per 10 ms duty cycle): after
    publishing the pose at time t it waits for the setpoint stamped t before advancing, so a
    slow machine delays the test but never changes what it sees.
    """

    def __init__(self, probe, *, start=(-0.06, 0.15), period=0.01):
        self.probe = probe
        self.period = period
        self.t = 0.0
        self.sp, self.v, self.t_sp = list(start), [0.0, 0.0], 0.0
        self.cond = threading.Condition()
        self.pub = probe.publisher(PoseStamped, 'xy_stage/pose')
        probe.node.create_subscription(StageSetpoint, 'xy_stage/command', self._on_cmd, 100)
        self._skip = 0
        self.running = True
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _on_cmd(self, msg):
        with self.cond:
            self.sp, self.v = [msg.x, msg.y], [msg.vx, msg.vy]
            self.t_sp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            self.cond.notify_all()

    def position(self):
        with self.cond:
            dt = self.t - self.t_sp
            return self.sp[0] + self.v[0] * dt, self.sp[1] + self.v[1] * dt

    def _loop(self):
        while self.running:
            with self.cond:
                self.t = round(self.t + self.period * (1 + self._skip), 9)
                self._skip = 0
                t = self.t
            x, y = self.position()
            msg = PoseStamped()
            msg.header.stamp.sec = int(t)
            msg.header.stamp.nanosec = int(round((t - int(t)) * 1e9))
            msg.pose.position.x, msg.pose.position.y = x, y
            self.pub.publish(msg)
            with self.cond:
                self.cond.wait_for(lambda: self.t_sp >= t - 1e-9 or not self.running, timeout=0.5)
            time.sleep(0.002)

    def skip(self, messages: int) -> None:
        """Leave out the next ``messages`` poses, as a controller that fell behind would miss them."""
        with self.cond:
            self._skip = messages

    def stop(self):
        self.running = False
        self.thread.join(timeout=2)


@pytest.fixture
def rig(graph, probe):
    probe.subscribe('xy_stage/state', StageState)
    stage = KinematicStage(probe)
    graph.start('xy_stage', 'xy_stage', params={'use_sim_time': True, 'command_latency': 0.3})
    probe.wait_for('xy_stage/state', count=5, timeout=60, graph=graph)
    client = ThreadSafeActionClient(probe.node, MoveTo, 'xy_stage/move_to')
    assert client.wait_for_server(timeout_sec=30)
    yield stage, client
    stage.stop()


def _wait(future, timeout=60):
    deadline = time.monotonic() + timeout
    while not future.done():
        assert time.monotonic() < deadline, 'action future not done in time'
        time.sleep(0.01)
    return future.result()


def _send(client, x, y, speed, feedback=None):
    handle = _wait(client.send_goal_async(MoveTo.Goal(x=x, y=y, speed=speed), feedback_callback=feedback))
    assert handle.accepted
    return handle


def test_move_reached_with_feedback_and_limits(rig, probe):
    stage, client = rig
    feedback = []
    t_sent = stage.t
    handle = _send(client, 0.05, 0.15, 0.5, feedback=lambda fb: feedback.append(fb.feedback))
    result = _wait(handle.get_result_async()).result
    assert result.reached and result.reason == ''
    assert result.x == pytest.approx(0.05, abs=1e-5)
    x, y = stage.position()
    assert x == pytest.approx(0.05, abs=1e-5) and y == pytest.approx(0.15, abs=1e-9)
    assert feedback and feedback[0].distance_remaining > feedback[-1].distance_remaining
    states = probe.messages('xy_stage/state')
    t = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in states]
    vx = [s.vx for s in states]
    assert max(vx) == pytest.approx(0.5, abs=1e-9)
    assert all(-0.06 - 1e-9 <= s.setpoint_x <= 0.05 + 1e-9 for s in states)  # the profile never overshoots
    # Nothing moves during the 0.3 s command latency after the goal was sent.
    moving = [ti for ti, s in zip(t, states, strict=True) if s.state == StageState.STATE_MOVING]
    assert moving[0] >= t_sent + 0.3 - 1e-6
    acc = [abs(b - a) / (tb - ta) for a, b, ta, tb in zip(vx, vx[1:], t, t[1:], strict=False) if tb > ta]
    assert max(acc) <= 5.0 + 1e-6


@pytest.mark.parametrize(
    'x, y, speed, reason',
    [
        (0.30, 0.15, 0.1, 'x = 300.000 mm is outside the stage range'),
        (0.0, 0.15, 0.9, 'speed 900.000 mm/s exceeds the stage limit 720.0 mm/s'),
        (math.nan, 0.15, 0.1, 'not finite'),
    ],
)
def test_invalid_goal_aborted_with_reason_and_node_keeps_running(rig, graph, x, y, speed, reason):
    _stage, client = rig
    result = _wait(_send(client, x, y, speed).get_result_async())
    assert not result.result.reached
    assert reason in result.result.reason and result.result.reason.startswith('rejected: ')
    ok = _wait(_send(client, -0.05, 0.15, 0.3).get_result_async())
    assert ok.result.reached
    assert all(n.alive() for n in graph.nodes)


def _wait_until(predicate, timeout=60):
    assert wait_until(predicate, timeout=timeout), 'condition not met in time'


def test_preempt_and_cancel(rig):
    stage, client = rig
    first = _send(client, 0.15, 0.15, 0.1)
    _wait_until(lambda: stage.position()[0] > -0.05)  # the first move is under way
    second = _send(client, -0.1, 0.2, 0.4)
    r1 = _wait(first.get_result_async())
    assert not r1.result.reached and r1.result.reason.startswith('preempted by goal')
    r2 = _wait(second.get_result_async())
    assert r2.result.reached
    assert stage.position() == pytest.approx((-0.1, 0.2), abs=1e-5)
    third = _send(client, 0.15, 0.2, 0.1)
    _wait_until(lambda: stage.position()[0] > -0.08)
    _wait(third.cancel_goal_async())
    r3 = _wait(third.get_result_async())
    assert not r3.result.reached and r3.result.reason == 'cancelled by the client'
    t_cancel = stage.t
    _wait_until(lambda: stage.t > t_cancel + 0.1)  # braking takes 0.1 / 5 = 0.02 s
    x_stop, _ = stage.position()
    _wait_until(lambda: stage.t > t_cancel + 0.4)
    assert stage.position()[0] == pytest.approx(x_stop, abs=1e-4)  # braked to a standstill
    assert -0.08 < x_stop < 0.0
    # A goal cancelled while it still waits for the latency never moves the stage.
    fourth = _send(client, 0.1, 0.2, 0.1)
    _wait(fourth.cancel_goal_async())
    r4 = _wait(fourth.get_result_async())
    assert r4.result.reason == 'cancelled before it started'
    assert stage.position()[0] == pytest.approx(x_stop, abs=1e-4)


def test_missed_pose_feedback_is_reported_as_a_gap(rig, graph):
    stage, _client = rig
    xy_stage = next(n for n in graph.nodes if n.name == 'xy_stage')
    pattern = re.compile(r'fell behind the simulation: 4 pose message\(s\) between ([\d.]+) and ([\d.]+) s')
    assert 'fell behind' not in xy_stage.output()  # lock-step: nothing missed so far
    stage.skip(4)
    _wait_until(lambda: pattern.search(xy_stage.output()) is not None)
    after, before = (float(v) for v in pattern.search(xy_stage.output()).groups())
    assert before - after == pytest.approx(0.05, abs=1e-6)
    t_resumed = stage.t
    _wait_until(lambda: stage.t > t_resumed + 0.2)  # the controller ticks on as before
    assert len(pattern.findall(xy_stage.output())) == 1


def test_idle_controller_uses_little_cpu(graph, probe):
    """With the simulation running and no goal, the controller ticks at its duty cycle and
    otherwise sleeps: well under half a core (a multi-threaded rclpy executor spun a whole core
    here, and starved the processes around it on a 2-core machine)."""
    from ros_harness import process_cpu_s

    probe.subscribe('xy_stage/state', StageState)
    graph.start('whisker_sim', 'sim', params={'rig': 'stage', 'marker_rate': 0.0})
    stage = graph.start('xy_stage', 'xy_stage', params={'use_sim_time': True})
    probe.wait_for('xy_stage/state', count=20, timeout=90, graph=graph)
    n0, c0, w0 = len(probe.messages('xy_stage/state')), process_cpu_s(stage.pid), time.monotonic()
    time.sleep(5.0)
    used = (process_cpu_s(stage.pid) - c0) / (time.monotonic() - w0)
    ticks = len(probe.messages('xy_stage/state')) - n0
    assert ticks > 100, f'only {ticks} duty cycles in 5 s'  # it did run: ~100 Hz of sim time
    assert used < 0.4, f'xy_stage used {used:.0%} of a core while idle'
