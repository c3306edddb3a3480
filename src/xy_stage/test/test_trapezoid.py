"""Trapezoidal profiles against closed forms."""

import math

import numpy as np
import pytest

from xy_stage.trapezoid import brake_plan, plan_move, profile_1d

A = 2.0  # m/s^2
V = 0.5  # m/s


def _end(phases):
    return sum(p.distance for p in phases), phases[-1].v1, sum(p.duration for p in phases)


def test_trapezoid_rest_to_rest_closed_form():
    # D = 0.4 m >= V^2/A = 0.125 m: trapezoid with T = D/V + V/A = 0.8 + 0.25 = 1.05 s.
    phases = profile_1d(0.4, cruise_speed=V, accel=A)
    dist, v_end, total = _end(phases)
    assert [round(p.duration, 12) for p in phases] == [0.25, 0.55, 0.25]
    assert dist == pytest.approx(0.4, abs=1e-12)
    assert v_end == pytest.approx(0.0, abs=1e-12)
    assert total == pytest.approx(1.05, abs=1e-12)


def test_triangle_when_too_short_to_cruise():
    # D = 0.02 m < 0.125 m: triangle, T = 2 sqrt(D/A) = 0.2 s, peak sqrt(A D) = 0.2 m/s.
    phases = profile_1d(0.02, cruise_speed=V, accel=A)
    assert len(phases) == 2
    assert phases[0].v1 == pytest.approx(0.2, abs=1e-12)
    assert _end(phases)[2] == pytest.approx(0.2, abs=1e-12)


def test_negative_distance_is_mirrored():
    phases = profile_1d(-0.4, cruise_speed=V, accel=A)
    assert _end(phases)[0] == pytest.approx(-0.4, abs=1e-12)
    assert min(p.v1 for p in phases) == pytest.approx(-V)


def test_reversal_from_speed_brakes_then_returns():
    # Moving at +0.2 m/s, target 0.1 m behind: brake 0.1 s over 0.01 m, then rest-to-rest 0.11 m back.
    phases = profile_1d(-0.1, cruise_speed=V, accel=A, v0=0.2)
    assert phases[0].duration == pytest.approx(0.1)
    assert phases[0].distance == pytest.approx(0.01)
    dist, v_end, total = _end(phases)
    assert dist == pytest.approx(-0.1, abs=1e-12)
    assert v_end == pytest.approx(0.0, abs=1e-12)
    # 0.11 m rest to rest: triangle? 0.11 < 0.125 -> T = 2 sqrt(0.11/2).
    assert total == pytest.approx(0.1 + 2 * math.sqrt(0.11 / A), abs=1e-12)


def test_overshoot_when_stop_distance_exceeds_target():
    # v0 = 0.4 m/s stops in 0.04 m; target 0.01 m ahead: brake past it and come back 0.03 m.
    phases = profile_1d(0.01, cruise_speed=V, accel=A, v0=0.4)
    assert _end(phases)[0] == pytest.approx(0.01, abs=1e-12)
    assert _end(phases)[2] == pytest.approx(0.2 + 2 * math.sqrt(0.03 / A), abs=1e-12)


def test_start_faster_than_new_cruise_speed_slows_down():
    phases = profile_1d(0.5, cruise_speed=0.2, accel=A, v0=0.4)
    assert phases[0].accel == -A and phases[0].v1 == pytest.approx(0.2)
    assert max(abs(p.v0) for p in phases) == pytest.approx(0.4)
    assert _end(phases)[0] == pytest.approx(0.5, abs=1e-12)
    # time: 0.1 (slow) + cruise (0.5 - 0.04)/0.2 = 2.3 + 0.1 (stop) = 2.5 s
    assert _end(phases)[2] == pytest.approx(2.5, abs=1e-12)


def test_continuing_move_from_speed_closed_form():
    # v0 = 0.2 along the line, D = 0.4: accel 0.15 s to 0.5 (0.0525 m), brake 0.0625 m, cruise 0.285 m.
    phases = profile_1d(0.4, cruise_speed=V, accel=A, v0=0.2)
    assert _end(phases)[2] == pytest.approx(0.15 + 0.285 / 0.5 + 0.25, abs=1e-12)


@pytest.mark.parametrize('bad', [0.0, -1.0, math.nan, math.inf])
def test_bad_limits_raise(bad):
    with pytest.raises(ValueError, match='cruise_speed'):
        profile_1d(0.1, cruise_speed=bad, accel=A)
    with pytest.raises(ValueError, match='accel'):
        profile_1d(0.1, cruise_speed=V, accel=bad)


def test_plan_2d_diagonal_sampling_and_limits():
    plan = plan_move((0.0, 0.0), (0.3, 0.4), speed=V, accel=A, start_time=1.0)
    assert plan.duration == pytest.approx(1.25)  # D = 0.5 m: 0.5/0.5 + 0.5/2
    assert plan.end_time == pytest.approx(2.25)
    p, v = plan.sample(1.0 + 0.25)  # end of the ramp: 0.0625 m along (0.6, 0.8) at 0.5 m/s
    np.testing.assert_allclose(p, [0.0375, 0.05], atol=1e-12)
    np.testing.assert_allclose(v, [0.3, 0.4], atol=1e-12)
    p, v = plan.sample(5.0)
    np.testing.assert_allclose(p, [0.3, 0.4])
    np.testing.assert_allclose(v, [0.0, 0.0])
    assert plan.peak_speed == pytest.approx(V)
    assert plan.peak_accel == pytest.approx(A)
    # Dense sampling: finite differences never exceed the limits.
    t = np.linspace(0.9, 2.4, 3001)
    pos = np.array([plan.sample(ti)[0] for ti in t])
    speed = np.hypot(*np.diff(pos, axis=0).T) / np.diff(t)
    assert speed.max() <= V + 1e-9


def test_plan_2d_non_collinear_start_velocity_brakes_first():
    # Moving +x at 0.2 m/s, new target straight +y: brake 0.1 s (0.01 m in x), then go.
    plan = plan_move((0.0, 0.0), (0.0, 0.2), speed=V, accel=A, start_velocity=(0.2, 0.0))
    assert plan.segments[0].duration == pytest.approx(0.1)
    p, v = plan.sample(0.1)
    np.testing.assert_allclose(p, [0.01, 0.0], atol=1e-12)
    np.testing.assert_allclose(v, [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(plan.sample(10.0)[0], [0.0, 0.2])
    assert plan.peak_accel == pytest.approx(A)


def test_brake_plan_stops_at_closed_form_distance():
    plan = brake_plan((0.1, 0.1), (0.0, -0.4), accel=A)
    assert plan.duration == pytest.approx(0.2)
    np.testing.assert_allclose(plan.target, [0.1, 0.06])
