"""Whisk pattern generation: the waveform and cycle bookkeeping of the whisk generator node.

ROS-free, so it is unit-testable and reusable by offline dataset generators.

Waveform (one cycle of period ``T = 1 / frequency``, protraction taking ``protraction_fraction``
of it):

* the whisk angle ``theta`` is the protraction angle of the whisking actuators [rad]; the
  *retracted* angle is ``setpoint - amplitude / 2``, the *protracted* angle ``setpoint +
  amplitude / 2`` (``amplitude`` is peak-to-peak, ``setpoint`` the mean angle of the
  open-loop cycle, as in the rat literature);
* protraction, ``0 <= t < T_p``: a raised cosine from the retracted to the protracted angle,
  ``theta = lo + (hi - lo) * (1 - cos(pi * t / T_p)) / 2``;
* retraction, ``T_p <= t < T``: a raised cosine from the angle reached at the end of
  protraction back to the retracted angle over ``T - T_p``.

Both halves start and end with zero velocity, so the actuator is never asked for a velocity
step. Contact-modulated whisking (the rat's minimal-impingement policy, Mitchinson et al. 2007;
Evans et al. 2010): a contact onset during protraction ends the protraction at once, at the
angle reached, and retraction starts from there. The cycle keeps its planned end, so the
whisking rhythm (the central pattern generator) is unchanged and only the amplitude of that
whisk is reduced; a perception node still gets one whisk every ``T``.

Times are integer nanoseconds of simulation time, as in ``builtin_interfaces/Time``, so that
cycle boundaries never drift however long the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import IntEnum

import numpy as np

NS_PER_S = 1_000_000_000

MODES = ('open_loop', 'contact_modulated')


def raised_cosine(start: float, end: float, phase: np.ndarray | float) -> np.ndarray | float:
    """Return ``start + (end - start) * (1 - cos(pi * phase)) / 2`` with ``phase`` clipped to [0, 1]."""
    phase = np.clip(phase, 0.0, 1.0)
    value: np.ndarray | float = start + (end - start) * 0.5 * (1.0 - np.cos(np.pi * phase))
    return value


def raised_cosine_rate(start: float, end: float, duration: float, phase: np.ndarray | float) -> np.ndarray | float:
    """Time derivative [rad/s] of :func:`raised_cosine` over a segment lasting ``duration`` seconds."""
    inside = (np.asarray(phase) >= 0.0) & (np.asarray(phase) <= 1.0)
    rate = (end - start) * 0.5 * np.pi / duration * np.sin(np.pi * np.clip(phase, 0.0, 1.0))
    return np.where(inside, rate, 0.0)


@dataclass(frozen=True)
class WhiskParameters:
    """Shape of the open-loop whisk cycle.

    ``frequency`` [Hz] > 0; ``amplitude`` [rad] >= 0, peak to peak; ``setpoint`` [rad], the mean
    angle; ``protraction_fraction`` in (0, 1), the share of the cycle spent protracting.
    """

    frequency: float
    amplitude: float
    setpoint: float
    protraction_fraction: float = 0.5

    def __post_init__(self) -> None:
        for name in ('frequency', 'amplitude', 'setpoint', 'protraction_fraction'):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f'whisk parameter {name!r} must be a finite number, got {value!r}')
        if self.frequency <= 0.0:
            raise ValueError(f"whisk parameter 'frequency' must be > 0 Hz, got {self.frequency}")
        if self.frequency > 50.0:
            raise ValueError(f"whisk parameter 'frequency' must be <= 50 Hz, got {self.frequency}")
        if self.amplitude < 0.0:
            raise ValueError(f"whisk parameter 'amplitude' must be >= 0 rad, got {self.amplitude}")
        if not 0.0 < self.protraction_fraction < 1.0:
            raise ValueError(
                f"whisk parameter 'protraction_fraction' must be in (0, 1), got {self.protraction_fraction}"
            )

    @property
    def period_ns(self) -> int:
        return round(NS_PER_S / self.frequency)

    @property
    def retracted_angle(self) -> float:
        return self.setpoint - 0.5 * self.amplitude

    @property
    def protracted_angle(self) -> float:
        return self.setpoint + 0.5 * self.amplitude


@dataclass
class Cycle:
    """One whisk cycle: its boundaries [ns] and, once protraction ended, where it ended."""

    index: int
    params: WhiskParameters
    start_ns: int
    planned_retraction_ns: int
    end_ns: int
    retraction_ns: int = -1
    peak_angle: float = float('nan')
    contact_terminated: bool = False

    def __post_init__(self) -> None:
        if self.retraction_ns < 0:
            self.retraction_ns = self.planned_retraction_ns
            self.peak_angle = self.params.protracted_angle

    @classmethod
    def plan(cls, index: int, start_ns: int, params: WhiskParameters) -> Cycle:
        period = params.period_ns
        retraction = start_ns + round(period * params.protraction_fraction)
        return cls(
            index=index, params=params, start_ns=start_ns, planned_retraction_ns=retraction, end_ns=start_ns + period
        )

    def angle(self, t_ns: np.ndarray | int) -> np.ndarray | float:
        """Commanded whisk angle [rad] at times ``t_ns`` (held at the ends outside the cycle)."""
        t = np.asarray(t_ns, dtype=np.int64)
        lo = self.params.retracted_angle
        protraction = raised_cosine(
            lo, self.params.protracted_angle, (t - self.start_ns) / (self.planned_retraction_ns - self.start_ns)
        )
        retraction = raised_cosine(self.peak_angle, lo, (t - self.retraction_ns) / (self.end_ns - self.retraction_ns))
        out = np.where(t < self.retraction_ns, protraction, retraction)
        return float(out) if out.ndim == 0 else out

    def rate(self, t_ns: np.ndarray | int) -> np.ndarray | float:
        """Time derivative [rad/s] of :meth:`angle` (one-sided at the segment boundaries)."""
        t = np.asarray(t_ns, dtype=np.int64)
        lo = self.params.retracted_angle
        t_p = (self.planned_retraction_ns - self.start_ns) / NS_PER_S
        t_r = (self.end_ns - self.retraction_ns) / NS_PER_S
        protraction = raised_cosine_rate(lo, self.params.protracted_angle, t_p, (t - self.start_ns) / NS_PER_S / t_p)
        retraction = raised_cosine_rate(self.peak_angle, lo, t_r, (t - self.retraction_ns) / NS_PER_S / t_r)
        out = np.where(t < self.retraction_ns, protraction, retraction)
        return float(out) if out.ndim == 0 else out

    def end_protraction(self, t_ns: int) -> None:
        """End the protraction at ``t_ns`` (contact): retraction starts from the angle reached."""
        if not self.start_ns <= t_ns < self.retraction_ns:
            raise ValueError(f'cycle {self.index} is not protracting at t={t_ns} ns')
        self.peak_angle = float(self.angle(t_ns))
        self.retraction_ns = int(t_ns)
        self.contact_terminated = True


class EventKind(IntEnum):
    """Same values as whisker_interfaces/msg/WhiskCycle EVENT_*."""

    CYCLE_START = 0
    PROTRACTION_END = 1
    CYCLE_END = 2


@dataclass(frozen=True)
class WhiskEvent:
    kind: EventKind
    stamp_ns: int
    cycle: Cycle  # a snapshot: later revisions of the live cycle do not change it


@dataclass(frozen=True)
class Trajectory:
    """Whisk angle way-points: absolute times ``stamp_ns + offsets_ns``, angles and rates."""

    stamp_ns: int
    offsets_ns: np.ndarray
    angles: np.ndarray
    rates: np.ndarray

    @property
    def times_ns(self) -> np.ndarray:
        times: np.ndarray = self.stamp_ns + self.offsets_ns
        return times


@dataclass
class _CycleState:
    cycle: Cycle
    started: bool = False
    protraction_reported: bool = False
    ended: bool = False


@dataclass
class WhiskPattern:
    """The whisk generator's plan: cycles, their events and the trajectories to send.

    Feed it the simulation clock with :meth:`update` and contact onsets with :meth:`contact`;
    each returns what to publish. The trajectory of cycle ``k + 1`` is sent when cycle ``k``
    starts (one cycle ahead); cycle 0 is sent at the first clock time seen and starts
    ``start_delay_ns`` later, so the simulator can move the whisker there smoothly. Parameter changes
    apply from the next cycle not yet planned. A clock that goes backwards (simulation reset)
    restarts the plan at cycle 0.
    """

    params: WhiskParameters
    mode: str = 'open_loop'
    point_period_ns: int = 5_000_000
    start_delay_ns: int = 200_000_000
    _cycles: list[_CycleState] = field(default_factory=list, init=False, repr=False)
    _now_ns: int | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self.set_mode(self.mode)
        if self.point_period_ns <= 0:
            raise ValueError(f'point_period_ns must be > 0, got {self.point_period_ns}')
        if self.start_delay_ns < 0:
            raise ValueError(f'start_delay_ns must be >= 0, got {self.start_delay_ns}')

    def set_mode(self, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f'whisk mode must be one of {MODES}, got {mode!r}')
        self.mode = mode

    def set_parameters(self, params: WhiskParameters) -> None:
        """Use ``params`` from the next cycle that is not yet planned."""
        self.params = params

    def reset(self) -> None:
        self._cycles.clear()
        self._now_ns = None

    @property
    def cycles(self) -> list[Cycle]:
        return [state.cycle for state in self._cycles]

    def current_cycle(self) -> Cycle | None:
        """The cycle containing the last clock time seen, if any."""
        if self._now_ns is None:
            return None
        for state in self._cycles:
            if state.cycle.start_ns <= self._now_ns < state.cycle.end_ns:
                return state.cycle
        return None

    def trajectory(self, cycles: list[Cycle], *, from_ns: int | None = None) -> Trajectory:
        """Way-points of consecutive ``cycles`` every ``point_period_ns``, starting at ``from_ns``.

        Every cycle boundary and retraction start is a way-point, so linear interpolation
        between way-points reproduces the turning points exactly.
        """
        start = cycles[0].start_ns if from_ns is None else int(from_ns)
        times: list[np.ndarray] = []
        for cycle in cycles:
            lo = max(start, cycle.start_ns)
            grid = np.arange(lo, cycle.end_ns, self.point_period_ns, dtype=np.int64)
            times.append(grid)
            times.append(np.array([cycle.retraction_ns, cycle.end_ns], dtype=np.int64))
        t = np.unique(np.concatenate(times))
        t = t[t >= start]
        angles = np.empty(t.shape)
        rates = np.empty(t.shape)
        for cycle in cycles:
            # A boundary shared by two cycles takes the later cycle's value (identical angles).
            inside = (t >= cycle.start_ns) & (t <= cycle.end_ns)
            angles[inside] = cycle.angle(t[inside])
            rates[inside] = cycle.rate(t[inside])
        return Trajectory(stamp_ns=start, offsets_ns=t - start, angles=angles, rates=rates)

    def update(self, now_ns: int) -> tuple[list[WhiskEvent], list[Trajectory]]:
        """Advance the plan to simulation time ``now_ns``; return the events and trajectories due."""
        now_ns = int(now_ns)
        if self._now_ns is not None and now_ns < self._now_ns:
            self.reset()
        self._now_ns = now_ns
        events: list[WhiskEvent] = []
        trajectories: list[Trajectory] = []
        if not self._cycles:
            first = Cycle.plan(0, now_ns + self.start_delay_ns, self.params)
            self._cycles = [_CycleState(first)]
            trajectories.append(self.trajectory([first]))
        while True:
            due = self._next_event(now_ns)
            if due is None:
                break
            kind, state = due
            cycle = state.cycle
            if kind is EventKind.CYCLE_START:
                state.started = True
                events.append(WhiskEvent(kind, cycle.start_ns, replace(cycle)))
                if state is self._cycles[-1]:
                    nxt = Cycle.plan(self._cycles[-1].cycle.index + 1, self._cycles[-1].cycle.end_ns, self.params)
                    self._cycles.append(_CycleState(nxt))
                    trajectories.append(self.trajectory([nxt]))
            elif kind is EventKind.PROTRACTION_END:
                state.protraction_reported = True
                events.append(WhiskEvent(kind, cycle.retraction_ns, replace(cycle)))
            else:
                state.ended = True
                events.append(WhiskEvent(kind, cycle.end_ns, replace(cycle)))
        # Forget finished cycles, keeping the plan short.
        self._cycles = [s for s in self._cycles if not s.ended]
        return events, trajectories

    def _next_event(self, now_ns: int) -> tuple[EventKind, _CycleState] | None:
        """The earliest unreported event at or before ``now_ns`` (a cycle's end before the next start)."""
        best: tuple[int, int, EventKind, _CycleState] | None = None
        for order, state in enumerate(self._cycles):
            cycle = state.cycle
            if not state.started:
                candidate = (cycle.start_ns, EventKind.CYCLE_START)
            elif not state.protraction_reported:
                candidate = (cycle.retraction_ns, EventKind.PROTRACTION_END)
            elif not state.ended:
                candidate = (cycle.end_ns, EventKind.CYCLE_END)
            else:
                continue
            if candidate[0] <= now_ns:
                key = (candidate[0], order, candidate[1], state)
                if best is None or key[:2] < best[:2]:
                    best = key
        if best is None:
            return None
        return best[2], best[3]

    def contact(self, onset_ns: int) -> tuple[list[WhiskEvent], list[Trajectory]]:
        """React to a contact onset at ``onset_ns`` (contact-modulated mode only).

        If the onset falls in the protraction of the current cycle, protraction ends at the
        later of the onset and the last clock time seen (the plan cannot change the past, and
        under load the event may arrive before the clock tick that follows it), and the revised
        trajectory, from then through the next planned cycle, is returned with the
        PROTRACTION_END event.
        Otherwise (open-loop mode, retraction, a stale event from an earlier cycle) nothing.
        """
        if self.mode != 'contact_modulated' or self._now_ns is None:
            return [], []
        now = self._now_ns
        for position, state in enumerate(self._cycles):
            cycle = state.cycle
            if not cycle.start_ns <= now < cycle.end_ns:
                continue
            end = max(now, int(onset_ns))
            if onset_ns < cycle.start_ns or end >= cycle.retraction_ns or cycle.contact_terminated:
                return [], []
            cycle.end_protraction(end)
            state.protraction_reported = True
            event = WhiskEvent(EventKind.PROTRACTION_END, end, replace(cycle))
            following = [s.cycle for s in self._cycles[position:]]
            return [event], [self.trajectory(following, from_ns=end)]
        return [], []
