"""The stage controller: validation, latency, duty cycle, preemption, cancel, settle."""

import math

import numpy as np
import pytest

from xy_stage.controller import GoalState, StageController, StageMode
from xy_stage.limits import GoalRejected, StageLimits

LIMITS = StageLimits((0.0, 0.35), (0.0, 0.65), max_speed=0.72, max_accel=4.0, repeatability=1e-5)


def _controller(latency=0.3, duty=0.01):
    c = StageController(LIMITS, duty_cycle=duty, latency=latency)
    c.measure(0.1, 0.1)
    return c


def _run(c, t0, t1, *, track=True, duty=0.01):
    """Tick from t0 to t1, the stage tracking the setpoints exactly; return (times, setpoints, finished)."""
    out, finished = [], []
    for k in range(round((t1 - t0) / duty) + 1):
        t = t0 + k * duty
        sp, done = c.tick(t)
        if track:
            c.measure(sp.x, sp.y)
        out.append(sp)
        finished += done
    return out, finished


@pytest.mark.parametrize(
    'x, y, speed, match',
    [
        (0.36, 0.1, 0.1, 'x = 360.000 mm is outside the stage range'),
        (0.1, -0.001, 0.1, 'y = -1.000 mm is outside'),
        (0.1, 0.1, 0.73, 'exceeds the stage limit 720.0 mm/s'),
        (0.1, 0.1, 0.0, 'must be > 0'),
        (math.nan, 0.1, 0.1, 'not finite'),
        (0.1, 0.1, math.nan, 'not finite'),
    ],
)
def test_invalid_goals_rejected_with_reason(x, y, speed, match):
    c = _controller()
    with pytest.raises(GoalRejected, match=match):
        c.submit(x, y, speed, stamp=0.0)
    assert c.pending_goals == [] and c.active_goal is None


def test_goal_before_any_pose_is_rejected():
    c = StageController(LIMITS, duty_cycle=0.01, latency=0.3)
    with pytest.raises(GoalRejected, match='no stage position'):
        c.submit(0.1, 0.1, 0.1, stamp=0.0)


def test_latency_then_trapezoid_then_reached():
    c = _controller(latency=0.3)
    goal = c.submit(0.2, 0.1, 0.2, stamp=0.0)  # 0.1 m at 0.2 m/s, 4 m/s^2: T = 0.5 + 0.05 = 0.55 s
    sps, finished = _run(c, 0.0, 1.0)
    t = np.array([s.t for s in sps])
    x = np.array([s.x for s in sps])
    assert np.all(x[t <= 0.3 + 1e-9] == pytest.approx(0.1))  # nothing happens during the latency
    assert x[t > 0.31][0] > 0.1
    assert goal.state is GoalState.REACHED and finished == [goal]
    assert goal.end_time == pytest.approx(0.3 + 0.55, abs=0.011)  # next duty-cycle tick after the profile end
    speed = np.hypot(np.diff(x), 0) / 0.01
    assert speed.max() <= 0.2 + 1e-9


def test_duty_cycle_holds_setpoint_between_ticks():
    c = _controller(latency=0.0, duty=0.05)
    c.submit(0.2, 0.1, 0.2, stamp=0.0)
    a, _ = c.tick(0.0)
    b, _ = c.tick(0.04)
    d, _ = c.tick(0.05)
    assert b is a
    assert d.t == 0.05 and d.vx > 0


def test_new_goal_preempts_and_old_motion_continues_during_latency():
    c = _controller(latency=0.3)
    first = c.submit(0.3, 0.1, 0.2, stamp=0.0)
    _run(c, 0.0, 0.5)  # moving since 0.3 s
    second = c.retract(0.05, 0.1, stamp=0.5)
    assert first.state is GoalState.ABORTED and first.reason == f'preempted by goal {second.goal_id}'
    sps, finished = _run(c, 0.51, 0.8)
    vx = np.array([s.vx for s in sps])
    assert np.all(vx[:29] > 0)  # still the old move until 0.5 + 0.3 s
    assert c.mode(0.8) is StageMode.RETRACTING
    sps, finished = _run(c, 0.81, 2.0)
    assert min(s.vx for s in sps) == pytest.approx(-0.72)  # retraction at the top speed
    assert second.state is GoalState.REACHED and second in finished
    assert c.measured == pytest.approx([0.05, 0.1])


def test_retract_target_clipped_into_range():
    c = _controller(latency=0.0)
    goal = c.retract(-0.2, 0.1, stamp=0.0)
    assert (goal.x, goal.y) == (0.0, 0.1)


def test_cancel_brakes_after_latency():
    c = _controller(latency=0.1)
    goal = c.submit(0.3, 0.1, 0.4, stamp=0.0)
    _run(c, 0.0, 0.4)  # cruising at 0.4 m/s since 0.2 s
    assert c.cancel(goal.goal_id, stamp=0.4)
    sps, _finished = _run(c, 0.41, 1.0)
    assert goal.state is GoalState.CANCELLED and goal.end_time == pytest.approx(0.5)
    x_stop = sps[-1].x
    # position at 0.5 s plus the braking distance 0.4^2 / (2*4) = 0.02 m
    x_at_cancel = 0.1 + 0.02 + 0.4 * (0.5 - 0.1 - 0.1)
    assert x_stop == pytest.approx(x_at_cancel + 0.02, abs=1e-9)
    assert not c.cancel(goal.goal_id, stamp=1.0)


def test_not_settling_aborts_with_reason():
    c = StageController(LIMITS, duty_cycle=0.01, latency=0.0, settle_timeout=0.2)
    c.measure(0.1, 0.1)
    goal = c.submit(0.11, 0.1, 0.1, stamp=0.0)
    _run(c, 0.0, 1.0, track=False)  # the stage never moves
    assert goal.state is GoalState.ABORTED
    assert 'did not settle' in goal.reason and 'error 10.000 mm' in goal.reason


def test_abort_all_ends_goals_and_holds_position():
    c = _controller(latency=0.0)
    goal = c.submit(0.3, 0.1, 0.2, stamp=0.0)
    _run(c, 0.0, 0.2)
    c.measure(0.12, 0.1)
    finished = c.abort_all('the simulation was reset', stamp=0.0)
    assert finished == [goal] and goal.state is GoalState.ABORTED
    assert goal.reason == 'the simulation was reset'
    sp, _ = c.tick(0.0)
    assert (sp.x, sp.y, sp.vx, sp.vy) == (0.12, 0.1, 0.0, 0.0)


def test_acting_and_quiet_ticks():
    """What a caller ticking ahead of its plant relies on: a tick acts once per duty cycle, and is
    quiet (its setpoint independent of the measured position) unless a command is due or the
    running goal's profile has ended; a command's latency counts from its stamp."""
    c = _controller(latency=0.3)
    assert c.acts_at(0.0) and c.quiet_at(0.0)  # no tick yet, nothing to do
    c.tick(0.0)
    assert not c.acts_at(0.0099) and c.acts_at(0.01 - 1e-10)
    goal = c.submit(0.2, 0.1, 0.2, stamp=0.0)  # 0.1 m at 0.2 m/s: ends at 0.3 + 0.55 s
    assert c.quiet_at(0.29) and not c.quiet_at(0.3)  # the goal starts at 0.3 s
    assert c.takes_effect_by(0.0, 0.3) and not c.takes_effect_by(0.001, 0.3)
    _run(c, 0.01, 0.3)
    assert goal.state is GoalState.ACTIVE
    assert c.quiet_at(0.84) and not c.quiet_at(0.86)  # then it is checked against the measurement


def test_quiet_ticks_do_not_depend_on_the_measured_position():
    """Ticked through its quiet ticks without any measurement, a controller issues the setpoints
    of one measured (here: off the profile) at every tick."""
    measured, blind = _controller(latency=0.3), _controller(latency=0.3)
    for c in (measured, blind):
        c.submit(0.2, 0.1, 0.2, stamp=0.0)
    times = [k * 0.01 for k in range(85)]  # the profile ends at 0.85 s
    expected, quiet = [], []
    for t in times:
        measured.measure(0.05, 0.3)
        expected.append(measured.tick(t)[0])
        quiet.append(blind.quiet_at(t))
        assert blind.tick(t)[0] == expected[-1]
    assert quiet.count(False) == 1 and not quiet[30]  # only the goal's start at 0.3 s
