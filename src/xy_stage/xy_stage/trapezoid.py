"""Trapezoidal motion profiles of the XY stage (ROS-free).

A move is a straight line from the current commanded position to a target, travelled with
constant acceleration ``accel`` up to a cruise speed, at that speed, and with constant
deceleration to rest at the target: a trapezoid in speed over time (a triangle when the
distance is too short to reach the cruise speed). This is how point-to-point controllers
such as the Yamaha RCX 222 of Evans et al. (2010) drive their axes.

A new move may start while the stage is still moving (a preempting goal, a retraction):

* if the current velocity lies along the new line (e.g. a reversal for a retraction), the
  profile starts from that velocity: it brakes, reverses or keeps going as needed, never
  exceeding ``accel`` or ``max(cruise speed, current speed)``;
* otherwise the stage first brakes to rest along its current direction and then starts the
  new line from rest, so the path stays a sequence of straight lines.

A plan is a list of :class:`Segment` of constant acceleration, so sampling it, and checking
its speed and acceleration, is exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_EPS = 1e-12


@dataclass(frozen=True)
class Phase:
    """One phase of a 1-D profile: constant ``accel`` for ``duration`` seconds from speed ``v0``."""

    duration: float
    v0: float
    accel: float

    @property
    def v1(self) -> float:
        """Speed at the end of the phase."""
        return self.v0 + self.accel * self.duration

    @property
    def distance(self) -> float:
        """Signed distance covered during the phase."""
        return self.v0 * self.duration + 0.5 * self.accel * self.duration**2


def _check_positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f'{name} must be a finite number > 0, got {value!r}')


def _rest_to_rest(distance: float, cruise_speed: float, accel: float) -> list[Phase]:
    """Phases of a move of ``distance`` >= 0 from rest to rest."""
    if distance <= _EPS:
        return []
    peak = min(cruise_speed, math.sqrt(accel * distance))
    t_ramp = peak / accel
    cruise = distance - peak * peak / accel
    phases = [Phase(t_ramp, 0.0, accel)]
    if cruise > _EPS:
        phases.append(Phase(cruise / peak, peak, 0.0))
    phases.append(Phase(t_ramp, peak, -accel))
    return phases


def _mirror(phases: list[Phase]) -> list[Phase]:
    return [Phase(p.duration, -p.v0, -p.accel) for p in phases]


def profile_1d(distance: float, *, cruise_speed: float, accel: float, v0: float = 0.0) -> list[Phase]:
    """Phases that move a signed ``distance`` and end at rest, starting at speed ``v0``.

    The speed never exceeds ``max(cruise_speed, |v0|)`` in magnitude and the acceleration
    never exceeds ``accel``. When the stopping distance ``v0**2 / (2 accel)`` overshoots the
    target, the profile brakes to rest past it and comes back (what a real drive does).
    """
    _check_positive('cruise_speed', cruise_speed)
    _check_positive('accel', accel)
    if not (math.isfinite(distance) and math.isfinite(v0)):
        raise ValueError(f'distance and v0 must be finite, got {distance!r}, {v0!r}')
    if distance < 0.0:
        return _mirror(profile_1d(-distance, cruise_speed=cruise_speed, accel=accel, v0=-v0))
    if v0 < 0.0:
        # Moving away from the target: brake to rest, then a fresh move from there.
        brake = Phase(-v0 / accel, v0, accel)
        return [brake] + _rest_to_rest(distance - brake.distance, cruise_speed, accel)
    stop_distance = v0 * v0 / (2.0 * accel)
    if stop_distance > distance + _EPS:
        # Cannot stop in time: brake to rest past the target, then come back.
        brake = Phase(v0 / accel, v0, -accel)
        back = profile_1d(distance - stop_distance, cruise_speed=cruise_speed, accel=accel)
        return [brake] + back
    if v0 > cruise_speed:
        # Slow down to the (new, lower) cruise speed, cruise, and brake.
        cruise = distance - stop_distance
        phases = [Phase((v0 - cruise_speed) / accel, v0, -accel)]
        if cruise > _EPS:
            phases.append(Phase(cruise / cruise_speed, cruise_speed, 0.0))
        phases.append(Phase(cruise_speed / accel, cruise_speed, -accel))
        return [p for p in phases if p.duration > _EPS]
    peak = min(cruise_speed, math.sqrt(accel * distance + 0.5 * v0 * v0))
    cruise = distance - (2.0 * peak * peak - v0 * v0) / (2.0 * accel)
    phases = [Phase((peak - v0) / accel, v0, accel)]
    if cruise > _EPS:
        phases.append(Phase(cruise / peak, peak, 0.0))
    phases.append(Phase(peak / accel, peak, -accel))
    return [p for p in phases if p.duration > _EPS]


@dataclass(frozen=True)
class Segment:
    """Constant acceleration ``a`` for ``duration`` s from position ``p0`` and velocity ``v0`` (2-D)."""

    t0: float
    duration: float
    p0: tuple[float, float]
    v0: tuple[float, float]
    a: tuple[float, float]

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity at ``t`` (held at the segment's ends), as arrays."""
        (vx, vy), (ax, ay), tau = self.v0, self.a, self._elapsed(t)
        return np.array(self.position_at(t)), np.array([vx + ax * tau, vy + ay * tau])

    def position_at(self, t: float) -> tuple[float, float]:
        """Position at ``t`` (held at the segment's ends). Computed per axis on floats, the same
        IEEE operations in the same order as on arrays, at a third of the cost (the stage
        controller samples a profile twice per duty cycle)."""
        (px, py), (vx, vy), (ax, ay), tau = self.p0, self.v0, self.a, self._elapsed(t)
        return px + vx * tau + 0.5 * ax * tau * tau, py + vy * tau + 0.5 * ay * tau * tau

    def _elapsed(self, t: float) -> float:
        """Time into the segment at ``t``, held to ``[0, duration]``."""
        return min(max(t - self.t0, 0.0), self.duration)


class MotionPlan:
    """A timed sequence of constant-acceleration segments ending at rest at ``target``."""

    def __init__(self, segments: list[Segment], *, start_time: float, start: np.ndarray, target: np.ndarray) -> None:
        self.segments = segments
        self.start_time = float(start_time)
        self.start = np.asarray(start, dtype=float).copy()
        self.target = np.asarray(target, dtype=float).copy()

    @property
    def end_time(self) -> float:
        """Time at which the plan comes to rest at the target."""
        if not self.segments:
            return self.start_time
        last = self.segments[-1]
        return last.t0 + last.duration

    @property
    def duration(self) -> float:
        return self.end_time - self.start_time

    @property
    def peak_speed(self) -> float:
        """Largest speed reached (speed is piecewise linear, so a segment's ends bound it)."""
        speeds = [0.0]
        for seg in self.segments:
            speeds.append(float(np.hypot(*seg.v0)))
            speeds.append(float(np.hypot(*seg.at(seg.t0 + seg.duration)[1])))
        return max(speeds)

    @property
    def peak_accel(self) -> float:
        return max([0.0] + [float(np.hypot(*seg.a)) for seg in self.segments])

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity of the plan at time ``t`` (held at the ends)."""
        seg = self._segment_at(t)
        if seg is not None:
            return seg.at(t)
        if self._before_start(t):
            return self.start.copy(), np.asarray(self.segments[0].v0, dtype=float)
        return self.target.copy(), np.zeros(2)

    def position_at(self, t: float) -> tuple[float, float]:
        """The position of :meth:`sample` at ``t`` as two floats, the same numbers: the stage
        controller samples a profile twice per duty cycle and needs no arrays for it."""
        seg = self._segment_at(t)
        if seg is not None:
            return seg.position_at(t)
        held = self.start if self._before_start(t) else self.target
        return float(held[0]), float(held[1])

    def _before_start(self, t: float) -> bool:
        """Whether ``t`` is at or before the start of a plan that moves."""
        return bool(self.segments) and t <= self.start_time

    def _segment_at(self, t: float) -> Segment | None:
        """The segment in progress at ``t``; None before the start, after the end, or for a plan
        that does not move."""
        if t <= self.start_time:
            return None
        for seg in self.segments:
            if t < seg.t0 + seg.duration:
                return seg
        return None

    def finished(self, t: float) -> bool:
        return t >= self.end_time


def _segments_along(phases: list[Phase], *, t0: float, p0: np.ndarray, direction: np.ndarray) -> list[Segment]:
    segments = []
    t, p = t0, np.asarray(p0, dtype=float)
    for ph in phases:
        segments.append(Segment(t, ph.duration, tuple(p), tuple(direction * ph.v0), tuple(direction * ph.accel)))
        t += ph.duration
        p = p + direction * ph.distance
    return segments


def plan_move(
    start: np.ndarray | tuple[float, float],
    target: np.ndarray | tuple[float, float],
    *,
    speed: float,
    accel: float,
    start_velocity: np.ndarray | tuple[float, float] = (0.0, 0.0),
    start_time: float = 0.0,
) -> MotionPlan:
    """Plan a straight-line trapezoidal move from ``start`` (moving at ``start_velocity``) to ``target``.

    ``speed`` is the cruise speed and ``accel`` the acceleration limit, both > 0.
    """
    _check_positive('speed', speed)
    _check_positive('accel', accel)
    p0 = np.asarray(start, dtype=float).reshape(2)
    p1 = np.asarray(target, dtype=float).reshape(2)
    v0 = np.asarray(start_velocity, dtype=float).reshape(2)
    if not (np.all(np.isfinite(p0)) and np.all(np.isfinite(p1)) and np.all(np.isfinite(v0))):
        raise ValueError(f'start, target and start_velocity must be finite, got {p0}, {p1}, {v0}')
    delta = p1 - p0
    dist = float(np.hypot(*delta))
    v0_norm = float(np.hypot(*v0))
    segments: list[Segment] = []
    t = float(start_time)
    if dist > _EPS:
        u = delta / dist
        along = float(v0 @ u)
        perp = v0 - along * u
        if float(np.hypot(*perp)) <= 1e-9 * max(1.0, v0_norm):
            segments = _segments_along(
                profile_1d(dist, cruise_speed=speed, accel=accel, v0=along), t0=t, p0=p0, direction=u
            )
            return MotionPlan(segments, start_time=start_time, start=p0, target=p1)
    if v0_norm > _EPS:
        # Not along the new line (or already at the target): brake to rest first.
        w = v0 / v0_norm
        brake = [Phase(v0_norm / accel, v0_norm, -accel)]
        segments = _segments_along(brake, t0=t, p0=p0, direction=w)
        t += brake[0].duration
        p0 = p0 + w * brake[0].distance
        delta = p1 - p0
        dist = float(np.hypot(*delta))
    if dist > _EPS:
        segments += _segments_along(_rest_to_rest(dist, speed, accel), t0=t, p0=p0, direction=delta / dist)
    return MotionPlan(segments, start_time=start_time, start=np.asarray(start, dtype=float), target=p1)


def brake_plan(
    start: np.ndarray | tuple[float, float],
    velocity: np.ndarray | tuple[float, float],
    *,
    accel: float,
    start_time: float = 0.0,
) -> MotionPlan:
    """Plan a stop at the acceleration limit from ``start`` moving at ``velocity``."""
    _check_positive('accel', accel)
    p0 = np.asarray(start, dtype=float).reshape(2)
    v0 = np.asarray(velocity, dtype=float).reshape(2)
    speed = float(np.hypot(*v0))
    if speed <= _EPS:
        return MotionPlan([], start_time=start_time, start=p0, target=p0)
    w = v0 / speed
    phase = Phase(speed / accel, speed, -accel)
    segments = _segments_along([phase], t0=start_time, p0=p0, direction=w)
    return MotionPlan(segments, start_time=start_time, start=p0, target=p0 + w * phase.distance)
