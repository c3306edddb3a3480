"""The simulator's whisk command: per-whisker piecewise-linear angle tracks fed by trajectories.

ROS-free (the sim node converts ``trajectory_msgs/JointTrajectory`` to plain arrays first).

Semantics, following ``joint_trajectory_controller`` where it applies:

* joint ``'whisk'`` commands every whisker; ``'<whisker>_whisk'`` (e.g. ``'r0w2_whisk'``)
  commands one; a trajectory names either ``'whisk'`` alone or per-whisker joints;
* way-point ``i`` is due at ``stamp + time_from_start[i]``; a zero stamp means "now";
* between way-points the angle is interpolated linearly; after the last one it is held;
* a new trajectory replaces, for the whiskers it names, everything planned from its first
  way-point on; what was planned before that is kept;
* the command is continuous: the track restarts at the angle commanded now and goes
  linearly to the first way-point still in the future, so a late or early trajectory never
  makes the actuator jump. Way-points already in the past are skipped; if all are, the
  last one is held from now on (the one case with a step, logged by the node).

What the servos get: :class:`WhiskRateLimiter` follows the commanded angles (any track, or a
step) with the whisking motors' speed and acceleration (``g1_rig.whisking.max_speed``,
``max_acceleration``), so that no accepted command can swing the modules faster than the
motors do (a +0.8 -> -0.8 rad step would otherwise destabilise the physics). A command within
the limits passes unchanged, to the bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from whisker_sim.whisk_pattern import Trajectory

WHOLE_ROW_JOINT = 'whisk'
JOINT_SUFFIX = '_whisk'


@dataclass(frozen=True)
class WhiskTrajectory:
    """A validated whisk trajectory: which whiskers, absolute way-point times [ns] (M,), angles (M, K).

    Column ``k`` of ``angles`` is whisker ``whisker_indices[k]``.
    """

    whisker_indices: tuple[int, ...]
    times_ns: np.ndarray
    angles: np.ndarray


def whisk_joint_names(whisker_names: Sequence[str]) -> list[str]:
    """The per-whisker whisk joint names the simulator accepts, e.g. ``['r0w0_whisk', ...]``."""
    return [name + JOINT_SUFFIX for name in whisker_names]


def parse_trajectory(
    joint_names: Sequence[str],
    whisker_names: Sequence[str],
    stamp_ns: int,
    offsets_ns: Sequence[int],
    positions: Sequence[Sequence[float]],
    *,
    now_ns: int,
    angle_limits: tuple[float, float],
) -> WhiskTrajectory:
    """Check a trajectory and return it in absolute times; ValueError says what is wrong.

    ``offsets_ns`` are the way-points' ``time_from_start``; ``positions[i]`` has one angle
    per joint in ``joint_names``; ``angle_limits`` is the actuator's (min, max) angle [rad].
    """
    if not joint_names:
        raise ValueError('no joint names')
    if len(set(joint_names)) != len(joint_names):
        raise ValueError(f'duplicate joint names {list(joint_names)}')
    if list(joint_names) == [WHOLE_ROW_JOINT]:
        indices = tuple(range(len(whisker_names)))
    elif WHOLE_ROW_JOINT in joint_names:
        raise ValueError(f"joint '{WHOLE_ROW_JOINT}' cannot be combined with per-whisker joints")
    else:
        known = {name: i for i, name in enumerate(whisk_joint_names(whisker_names))}
        unknown = [name for name in joint_names if name not in known]
        if unknown:
            raise ValueError(f'unknown joint(s) {unknown}: expected {WHOLE_ROW_JOINT!r} or some of {sorted(known)}')
        indices = tuple(known[name] for name in joint_names)
    if not offsets_ns:
        raise ValueError('no trajectory points')
    offsets = np.asarray(offsets_ns, dtype=np.int64)
    if offsets[0] < 0:
        raise ValueError(f'negative time_from_start {offsets[0] * 1e-9:g} s')
    if np.any(np.diff(offsets) <= 0):
        bad = int(np.argmax(np.diff(offsets) <= 0)) + 1
        raise ValueError(f'time_from_start must increase strictly: point {bad} is not after point {bad - 1}')
    for i, point in enumerate(positions):
        if len(point) != len(joint_names):
            raise ValueError(f'point {i} has {len(point)} positions for {len(joint_names)} joints')
    angles = np.asarray(positions, dtype=float).reshape(len(offsets), len(joint_names))
    if not np.all(np.isfinite(angles)):
        i = int(np.argmax(~np.all(np.isfinite(angles), axis=1)))
        raise ValueError(f'point {i} has a non-finite position {list(angles[i])}')
    lo, hi = angle_limits
    outside = (angles < lo) | (angles > hi)
    if np.any(outside):
        i, j = (int(k) for k in np.argwhere(outside)[0])
        raise ValueError(
            f'point {i} position {angles[i, j]:.4g} rad of joint {joint_names[j]!r} is outside the '
            f'whisk range [{lo:.4g}, {hi:.4g}] rad'
        )
    if len(indices) != len(joint_names):
        angles = np.repeat(angles, len(indices), axis=1)  # 'whisk': one column for every whisker
    base = now_ns if stamp_ns == 0 else stamp_ns
    return WhiskTrajectory(whisker_indices=indices, times_ns=base + offsets, angles=angles)


def parse_row_trajectory(
    traj: Trajectory, whisker_names: Sequence[str], *, now_ns: int, angle_limits: tuple[float, float]
) -> WhiskTrajectory:
    """:func:`parse_trajectory` of a whisk pattern's whole-row trajectory, as the sim node gets it
    from the generator (joint ``whisk``, one angle a way-point): for the drivers that step the
    simulator without the ROS graph and must see the same checks and times as the node."""
    return parse_trajectory(
        [WHOLE_ROW_JOINT],
        whisker_names,
        traj.stamp_ns,
        traj.offsets_ns.tolist(),
        traj.angles[:, None].tolist(),
        now_ns=now_ns,
        angle_limits=angle_limits,
    )


class WhiskCommand:
    """Per-whisker whisk angle tracks; :meth:`angles` evaluates them for a batch of sample times."""

    def __init__(self, num_whiskers: int, *, initial_angle: float = 0.0) -> None:
        if num_whiskers < 1:
            raise ValueError(f'num_whiskers must be >= 1, got {num_whiskers}')
        self._times = [np.array([0], dtype=np.int64) for _ in range(num_whiskers)]
        self._values = [np.array([float(initial_angle)]) for _ in range(num_whiskers)]
        self._shared = True  # every track identical: evaluate once

    @property
    def num_whiskers(self) -> int:
        return len(self._times)

    def angle_now(self, whisker: int, now_ns: int) -> float:
        return float(np.interp(now_ns, self._times[whisker], self._values[whisker]))

    def apply(self, trajectory: WhiskTrajectory, now_ns: int) -> bool:
        """Splice ``trajectory`` into the tracks it names. Return False if it lay wholly in the past."""
        times = trajectory.times_ns
        future = times > now_ns
        for column, w in enumerate(trajectory.whisker_indices):
            current = self.angle_now(w, now_ns)
            old_t, old_v = self._times[w], self._values[w]
            keep = (old_t > now_ns) & (old_t < times[0])
            if np.any(future):
                new_t = np.concatenate(([now_ns], old_t[keep], times[future]))
                new_v = np.concatenate(([current], old_v[keep], trajectory.angles[future, column]))
            else:
                new_t = np.array([now_ns], dtype=np.int64)
                new_v = np.array([trajectory.angles[-1, column]])
            self._times[w], self._values[w] = new_t.astype(np.int64), new_v
        self._shared = self._tracks_identical()
        return bool(np.any(future))

    def _tracks_identical(self) -> bool:
        first_t, first_v = self._times[0], self._values[0]
        return all(
            np.array_equal(first_t, t) and np.array_equal(first_v, v) for t, v in zip(self._times[1:], self._values[1:])
        )

    def angles(self, times_ns: np.ndarray) -> np.ndarray:
        """Commanded angles (n, W) at sample times ``times_ns`` (n,)."""
        t = np.asarray(times_ns, dtype=np.int64)
        if self._shared:
            column = np.interp(t, self._times[0], self._values[0])
            return np.repeat(column[:, None], self.num_whiskers, axis=1)
        return np.stack([np.interp(t, tt, vv) for tt, vv in zip(self._times, self._values)], axis=1)

    def prune(self, now_ns: int) -> None:
        """Drop way-points no longer needed at or after ``now_ns`` (keeps the tracks short)."""
        for w in range(self.num_whiskers):
            t = self._times[w]
            first = int(np.searchsorted(t, now_ns, side='right')) - 1
            if first > 0:
                self._times[w], self._values[w] = t[first:], self._values[w][first:]


class WhiskRateLimiter:
    """Second-order rate limiter of the whisking servos' targets, one per actuator, per sample.

    The limited target ``y`` follows the commanded angle ``r`` with ``|dy/dt| <= max_speed``
    and ``|d2y/dt2| <= max_acceleration`` (discrete: the change of ``y`` per sample period is at
    most ``max_speed * period``, the change of that change at most ``max_acceleration *
    period**2``). The commanded target is what a trajectory or :meth:`WhiskerSimulator.set_whisk_angle`
    asks for; the limited one is what the physics gets: the whisking motors cannot move faster,
    and a faster swing (1.6 rad in 1 ms) makes MuJoCo's solver diverge.

    While the output sits on the command and the command itself moves within the limits, the
    output is the command, bit for bit (the common case costs a few vectorised checks per
    batch). Otherwise, per sample and vectorised over the actuators: the output moves at the
    command's own rate plus the closing rate from which it can still brake to the command
    without overshoot (discrete-time braking at the acceleration limit), that rate clipped to
    the speed limit and reached at no more than the acceleration limit; once the command is
    reachable within the limits (position, speed and relative speed), the output lands on it.

    ``position`` (the last limited target), ``velocity`` [rad/s] and ``command`` (the last
    commanded target) are (W,) arrays; ``limited_samples`` counts the samples of which the
    output differed from the command since the last :meth:`reset`.
    """

    def __init__(
        self,
        num_actuators: int,
        *,
        max_speed: float,
        max_acceleration: float,
        period: float,
        initial_angle: float = 0.0,
    ) -> None:
        for name, value in (('max_speed', max_speed), ('max_acceleration', max_acceleration), ('period', period)):
            if isinstance(value, bool) or not (
                isinstance(value, (int, float, np.floating)) and np.isfinite(value) and value > 0
            ):
                raise ValueError(f'{name} must be a positive finite number, got {value!r}')
        if num_actuators < 1:
            raise ValueError(f'num_actuators must be >= 1, got {num_actuators}')
        self.max_speed = float(max_speed)
        self.max_acceleration = float(max_acceleration)
        self.period = float(period)
        # Per-sample units: the largest change of the target per sample, and of that change.
        self._max_step = self.max_speed * self.period
        self._max_step_change = self.max_acceleration * self.period**2
        self._num = int(num_actuators)
        self.reset(initial_angle)

    def reset(self, angle: float | np.ndarray = 0.0) -> None:
        """At rest on ``angle`` (scalar or (W,)): output and command there, speed zero."""
        self._position = np.array(np.broadcast_to(np.asarray(angle, dtype=float), (self._num,)))
        self._command = self._position.copy()
        self._step = np.zeros(self._num)  # the output's change over the last sample
        self._locked = True  # the output is the last command, to the bit
        self.limited_samples = 0

    @property
    def position(self) -> np.ndarray:
        return self._position.copy()

    @property
    def velocity(self) -> np.ndarray:
        return self._step / self.period

    @property
    def command(self) -> np.ndarray:
        return self._command.copy()

    def at_rest_on(self, target: np.ndarray) -> bool:
        """Whether the output rests on ``target`` (W,): holding it needs no limiting."""
        return self._locked and not self._step.any() and bool(np.all(self._command == target))

    def limit(self, commands: np.ndarray) -> np.ndarray:
        """The limited targets (n, W) of ``n`` samples commanded ``commands`` (n, W); advances the state.

        Returns ``commands`` itself when nothing is limited.
        """
        n = len(commands)
        if n == 0:
            return commands
        # Row 0: the output's change over the last sample; row k + 1: the command's change into sample k.
        steps = np.empty((n + 1, self._num))
        steps[0] = self._step
        np.subtract(commands[0], self._command, out=steps[1])
        np.subtract(commands[1:], commands[:-1], out=steps[2:])
        if self._locked:
            changes = steps[1:] - steps[:-1]
            np.abs(changes, out=changes)
            if changes.max() <= self._max_step_change and np.abs(steps).max() <= self._max_step:
                self._command = commands[-1].copy()
                self._position = self._command
                self._step = steps[-1].copy()
                return commands
        return self._limit_rows(commands, steps[1:])

    def _limit_rows(self, commands: np.ndarray, step: np.ndarray) -> np.ndarray:
        """The sample-by-sample recursion of :meth:`limit` (``step``: the command's change into
        each sample), back to passing the command through as soon as the output sits on it and
        the rest of the batch is within the limits."""
        n = len(commands)
        top, accel = self._max_step, self._max_step_change
        # rest_ok[k]: rows k.. move within the limits, each row's change judged from the row before.
        row_ok = np.all(np.abs(step) <= top, axis=1)
        row_ok[1:] &= np.all(np.abs(np.diff(step, axis=0)) <= accel, axis=1)
        rest_ok = np.append(np.logical_and.accumulate(row_ok[::-1])[::-1], True)
        out = np.empty_like(commands)
        y, d, previous = self._position, self._step, self._command
        k = 0
        while k < n:
            target = commands[k]
            lag = previous - y  # behind the command before its move of this sample
            land_step = target - y
            land = (np.abs(land_step) <= top) & (np.abs(land_step - d) <= accel) & (np.abs(lag) <= accel)
            brake = accel * (np.sqrt(0.25 + 2.0 * np.abs(lag) / accel) - 0.5)
            wanted = np.clip(step[k] + np.copysign(brake, lag), -top, top)
            limited_step = d + np.clip(wanted - d, -accel, accel)
            y = np.where(land, target, y + limited_step)
            d = np.where(land, land_step, limited_step)
            out[k] = y
            previous = target
            k += 1
            if land.all():
                if k < n and rest_ok[k + 1] and np.all(np.abs(step[k]) <= top) and np.all(np.abs(step[k] - d) <= accel):
                    out[k:] = commands[k:]
                    y, d, previous = commands[-1], step[-1], commands[-1]
                    break
            else:
                self.limited_samples += 1
        self._position = np.array(y, dtype=float)
        self._step = np.array(d, dtype=float)
        self._command = np.array(previous, dtype=float)
        self._locked = bool(np.array_equal(self._position, self._command))
        return out
