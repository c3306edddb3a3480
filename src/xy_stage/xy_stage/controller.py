"""The XY-stage controller: goals, latency, duty cycle and setpoints (ROS-free).

This models the point-to-point robot controller of Evans et al. (2010) (a Yamaha RCX 222 fed
over RS232 from a Matlab loop): the PC sends "move to (x, y) at speed v"; the controller
accepts it, and a command takes effect only after a latency (the paper measured about 300 ms
from contact to retraction, "due to the controller duty cycle"); the controller then integrates
the path (a trapezoidal profile, :mod:`xy_stage.trapezoid`) and streams setpoints to the drives
once per duty cycle.

Time is whatever clock the caller passes (the simulation time), so the controller behaves the
same at any real-time factor. The caller calls :meth:`StageController.tick` at least once per
duty cycle (extra calls inside one duty cycle return the same setpoint) and reports the
measured position with :meth:`StageController.measure`.

Goal semantics (also those of the ``xy_stage/move_to`` action):

* a goal outside the range, faster than the limit, or with NaN is rejected at once with the
  reason (:class:`~xy_stage.limits.GoalRejected`);
* a new goal preempts the current one: the current goal ends ABORTED ("preempted by goal N")
  when the new one is accepted, and the stage keeps executing the old motion until the new
  command takes effect, a latency later (a goal still waiting for its latency never starts);
* a cancel also takes effect after the latency: the stage then brakes at the acceleration
  limit and the goal ends CANCELLED;
* a goal is REACHED when its profile has ended and the measured position is within the
  repeatability of the target; ABORTED if that has not happened ``settle_timeout`` after the
  profile's end;
* a retraction (:meth:`StageController.retract`) is a goal at the top speed whose latency counts
  from the stamp of the contact that triggered it; its target is clipped into the range.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from xy_stage.limits import GoalRejected, StageLimits
from xy_stage.trapezoid import MotionPlan, brake_plan, plan_move


class GoalState(enum.Enum):
    PENDING = 'pending'  # accepted, waiting for the command latency
    ACTIVE = 'active'  # being executed
    REACHED = 'reached'
    CANCELLED = 'cancelled'
    ABORTED = 'aborted'


class StageMode(enum.IntEnum):
    """Same values as whisker_interfaces/StageState STATE_* constants."""

    IDLE = 0
    MOVING = 1
    RETRACTING = 2


@dataclass
class StageGoal:
    """One command to the controller and what became of it."""

    goal_id: int
    x: float
    y: float
    speed: float
    stamp: float  # time the command was issued (s)
    start_time: float  # time it takes effect: stamp + latency (s)
    retract: bool = False
    state: GoalState = GoalState.PENDING
    reason: str = ''
    cancel_time: float | None = None
    end_time: float | None = None
    final_position: tuple[float, float] | None = None

    @property
    def done(self) -> bool:
        return self.state in (GoalState.REACHED, GoalState.CANCELLED, GoalState.ABORTED)


@dataclass(frozen=True)
class Setpoint:
    """What the controller sends to the drives at time ``t``: position [m], feed-forward velocity [m/s].

    The velocity is the profile's mean velocity over the next duty cycle, so a drive that
    extrapolates ``(x, y) + (vx, vy) (t' - t)`` until the next setpoint follows the chord of the
    profile and arrives where the next setpoint starts: the commanded path is continuous.
    """

    t: float
    x: float
    y: float
    vx: float
    vy: float


@dataclass
class _Tick:
    time: float = -math.inf
    setpoint: Setpoint | None = None
    finished: list[StageGoal] = field(default_factory=list)


class StageController:
    """Point-to-point controller of the XY stage; see the module docstring for the semantics."""

    def __init__(
        self,
        limits: StageLimits,
        *,
        duty_cycle: float,
        latency: float,
        settle_timeout: float = 1.0,
        position: tuple[float, float] | None = None,
    ) -> None:
        if not (math.isfinite(duty_cycle) and duty_cycle > 0.0):
            raise ValueError(f'duty_cycle must be > 0 s, got {duty_cycle!r}')
        if not (math.isfinite(latency) and latency >= 0.0):
            raise ValueError(f'latency must be >= 0 s, got {latency!r}')
        if not (math.isfinite(settle_timeout) and settle_timeout > 0.0):
            raise ValueError(f'settle_timeout must be > 0 s, got {settle_timeout!r}')
        self.limits = limits
        self.duty_cycle = float(duty_cycle)
        self.latency = float(latency)
        self.settle_timeout = float(settle_timeout)
        self._next_id = 1
        self._pending: list[StageGoal] = []
        self._active: StageGoal | None = None
        self._plan: MotionPlan | None = None
        self._hold: np.ndarray | None = None if position is None else np.asarray(position, float).copy()
        self._measured: np.ndarray | None = None
        self._last = _Tick()
        self._finished: list[StageGoal] = []

    # ----------------------------------------------------------------- inputs
    def measure(self, x: float, y: float) -> None:
        """Report the measured stage position [m]."""
        self._measured = np.array([x, y], dtype=float)
        if self._hold is None:
            self._hold = self._measured.copy()

    @property
    def ready(self) -> bool:
        """True once the controller knows where the stage is."""
        return self._hold is not None

    def submit(self, x: float, y: float, speed: float, *, stamp: float) -> StageGoal:
        """Accept a move goal issued at time ``stamp``; raise GoalRejected with the reason if invalid."""
        self.limits.check_goal(x, y, speed)
        if not self.ready:
            raise GoalRejected('no stage position received yet')
        return self._accept(
            StageGoal(self._new_id(), float(x), float(y), float(speed), float(stamp), float(stamp) + self.latency)
        )

    def retract(self, x: float, y: float, *, stamp: float) -> StageGoal:
        """Retract to ``(x, y)`` (clipped into the range) at the top speed, ``latency`` after ``stamp``."""
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(stamp)):
            raise GoalRejected(f'retraction target ({x}, {y}) at {stamp} is not finite')
        if not self.ready:
            raise GoalRejected('no stage position received yet')
        cx, cy = self.limits.clip(float(x), float(y))
        return self._accept(
            StageGoal(
                self._new_id(), cx, cy, self.limits.max_speed, float(stamp), float(stamp) + self.latency, retract=True
            )
        )

    def cancel(self, goal_id: int, *, stamp: float) -> bool:
        """Cancel a goal; returns False if it is not running. Takes effect ``latency`` after ``stamp``."""
        for goal in self._pending:
            if goal.goal_id == goal_id:
                self._pending.remove(goal)
                self._finish(goal, GoalState.CANCELLED, 'cancelled before it started', stamp)
                return True
        if self._active is not None and self._active.goal_id == goal_id and self._active.cancel_time is None:
            self._active.cancel_time = float(stamp) + self.latency
            return True
        return False

    def abort_all(self, reason: str, *, stamp: float) -> list[StageGoal]:
        """End every pending and active goal ABORTED with ``reason`` (e.g. the simulation was reset),
        stop following the profile, and return those goals."""
        goals = list(self._pending) + ([self._active] if self._active is not None else [])
        for goal in goals:
            self._finish(goal, GoalState.ABORTED, reason, stamp)
        self._pending, self._active, self._plan = [], None, None
        self._hold = self._measured.copy() if self._measured is not None else self._hold
        self._last = _Tick()
        finished, self._finished = self._finished, []
        return finished

    # ------------------------------------------------------------------ clock
    def tick(self, now: float) -> tuple[Setpoint, list[StageGoal]]:
        """Advance to time ``now``: apply due commands, check goals, return the setpoint and finished goals.

        Calls less than a duty cycle after the previous tick return the previous setpoint (the
        controller only acts once per duty cycle); the finished goals are returned once.
        """
        if not self.ready:
            raise RuntimeError('StageController.tick() before any position was measured')
        if not self.acts_at(now):
            finished, self._finished = self._finished, []
            assert self._last.setpoint is not None  # acts_at() is True until the first setpoint
            return self._last.setpoint, finished
        self._apply_due(now)
        self._check_active(now)
        # The profile's position now and a duty cycle on, per axis on floats: the same IEEE
        # differences and quotients as on arrays, without creating any (a tick per duty cycle).
        dt = self.duty_cycle
        x, y = self._position_at(now)
        x_next, y_next = self._position_at(now + dt)
        setpoint = Setpoint(float(now), x, y, (x_next - x) / dt, (y_next - y) / dt)
        self._last = _Tick(now, setpoint)
        finished, self._finished = self._finished, []
        return setpoint, finished

    def acts_at(self, now: float) -> bool:
        """Whether :meth:`tick` at ``now`` would act: no tick yet, or a duty cycle since the last.

        Between two acting ticks the controller's state changes only through new commands, so a
        caller that steps its plant in batches can step from one acting tick to the next.
        """
        return self._last.setpoint is None or not now < self._last.time + self.duty_cycle - 1e-9

    def quiet_at(self, now: float) -> bool:
        """Whether a tick at ``now`` would only sample the profile: no command due, and no goal
        whose profile has ended (that one is checked against the measured position).

        A quiet tick's setpoint and effects do not depend on the measured position, so a caller
        may tick ahead of its plant through quiet ticks (given no new command in between, see
        :meth:`takes_effect_by`) and hand the plant their setpoints at once.
        """
        if any(_due(goal.start_time, now) for goal in self._pending):
            return False
        goal = self._active
        if goal is None:
            return True
        if goal.cancel_time is not None and _due(goal.cancel_time, now):
            return False
        return not self._plan_ended(now)

    def takes_effect_by(self, stamp: float, now: float) -> bool:
        """Whether a command issued at ``stamp`` would have taken effect at a tick at ``now``
        (its latency passed): what a caller ticking ahead must stop before."""
        return _due(float(stamp) + self.latency, now)

    # ------------------------------------------------------------------ state
    def commanded(self, now: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity of the motion profile at ``now``."""
        if self._plan is not None:
            return self._plan.sample(now)
        return self._held().copy(), np.zeros(2)

    def _position_at(self, now: float) -> tuple[float, float]:
        """The position of :meth:`commanded` at ``now`` as two floats."""
        if self._plan is not None:
            return self._plan.position_at(now)
        hold = self._held()
        return float(hold[0]), float(hold[1])

    def _held(self) -> np.ndarray:
        """The held position (no plan playing); RuntimeError before any position was measured."""
        if self._hold is None:
            raise RuntimeError('StageController.commanded() before any position was measured')
        return self._hold

    @property
    def active_goal(self) -> StageGoal | None:
        return self._active

    @property
    def pending_goals(self) -> list[StageGoal]:
        return list(self._pending)

    @property
    def measured(self) -> np.ndarray | None:
        return None if self._measured is None else self._measured.copy()

    def mode(self, now: float) -> StageMode:
        if self._active is not None and self._active.retract:
            return StageMode.RETRACTING
        if self._plan is not None and not self._plan.finished(now):
            return StageMode.MOVING
        return StageMode.IDLE

    def target(self) -> np.ndarray:
        """Final target of the current profile (the hold position when idle)."""
        if self._plan is not None:
            return self._plan.target.copy()
        if self._hold is None:
            raise RuntimeError('StageController.target() before any position was measured')
        return self._hold.copy()

    # -------------------------------------------------------------- internals
    def _new_id(self) -> int:
        goal_id, self._next_id = self._next_id, self._next_id + 1
        return goal_id

    def _accept(self, goal: StageGoal) -> StageGoal:
        reason = f'preempted by goal {goal.goal_id}'
        for old in self._pending:
            self._finish(old, GoalState.ABORTED, reason, goal.stamp)
        self._pending = [goal]
        if self._active is not None:
            self._finish(self._active, GoalState.ABORTED, reason, goal.stamp)
            self._active = None  # its plan keeps running until the new goal takes effect
        return goal

    def _finish(self, goal: StageGoal, state: GoalState, reason: str, now: float) -> None:
        goal.state, goal.reason, goal.end_time = state, reason, float(now)
        pos = self._measured if self._measured is not None else self._hold
        goal.final_position = (float(pos[0]), float(pos[1])) if pos is not None else None
        self._finished.append(goal)

    def _apply_due(self, now: float) -> None:
        due = [g for g in self._pending if _due(g.start_time, now)]
        for goal in due:
            self._pending.remove(goal)
            p, v = self.commanded(now)
            self._plan = plan_move(
                p, (goal.x, goal.y), speed=goal.speed, accel=self.limits.max_accel, start_velocity=v, start_time=now
            )
            self._hold = self._plan.target.copy()
            goal.state = GoalState.ACTIVE
            self._active = goal
        active = self._active
        if active is not None and active.cancel_time is not None and _due(active.cancel_time, now):
            p, v = self.commanded(now)
            self._plan = brake_plan(p, v, accel=self.limits.max_accel, start_time=now)
            self._hold = self._plan.target.copy()
            self._finish(active, GoalState.CANCELLED, 'cancelled by the client', now)
            self._active = None

    def _plan_ended(self, now: float) -> bool:
        return self._plan is not None and self._plan.finished(now)

    def _check_active(self, now: float) -> None:
        goal, plan = self._active, self._plan
        if goal is None or plan is None or not self._plan_ended(now):
            return
        measured = self._measured if self._measured is not None else plan.target
        error = float(np.hypot(*(measured - plan.target)))
        if error <= self.limits.repeatability:
            self._finish(goal, GoalState.REACHED, '', now)
            self._active = None
        elif now - plan.end_time > self.settle_timeout:
            reason = (
                f'stage did not settle within {self.limits.repeatability * 1e3:.3f} mm of the target: '
                f'error {error * 1e3:.3f} mm {self.settle_timeout:.2f} s after the profile ended'
            )
            self._finish(goal, GoalState.ABORTED, reason, now)
            self._active = None


def _due(start_time: float, now: float) -> bool:
    """Whether something that takes effect at ``start_time`` has at a tick at ``now``."""
    return start_time <= now + 1e-9
