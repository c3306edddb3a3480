"""The radial-distance x speed trial protocol of Evans et al. (2010) (ROS-free core).

One trial: the pole is placed ``start_gap`` (surface to resting whisker) beside the whisker at
radial distance ``r`` from its base; the whisker settles; the record starts; the stage is
commanded to approach in the +x or -x direction at speed ``v`` (through the controller, so the
command latency applies); when the deflection magnitude crosses the minimal-impingement
threshold the stage retracts at full speed (again after the latency); the record holds
``duration`` s (4 s) of both Hall axes at 1 kHz. Trials from the -x direction are simulated from
the -x side (the pole starts there and pushes the whisker toward -x); their deflections are then
converted (Hall x reflected about the trial's resting output, base-deflection x negated: the
record's ``mirrored`` flag) so all trials are equivalent for classification, as in the paper.

Sessions: each repeat of a grid is one recording session of the robot (the paper performed the
experiment twice), its trials randomly interleaved (:meth:`TrialGrid.trials`). On a simulator
with variability, every trial takes the session's draws at its position in the session
(:func:`draw_trial`): the stage's repeatability error, a change of the controller's latency and
the phase of its duty cycle, and the contact friction.

The same :class:`~xy_stage.controller.StageController` and :class:`~xy_stage.mi.ContactDetector`
as the ROS nodes drive the ROS-free ``WhiskerSimulator`` here (:func:`run_trial`,
:func:`run_trials`): this is the fast path for datasets. It steps the simulator in batches of
many samples between the controller ticks that change something (:class:`DirectStage`), which
gives bit for bit the trial of single samples. :mod:`xy_stage.trial_ros` runs the same protocol
over ROS topics against the real nodes.

Geometry (whisker_sim's stage rig): the whisker base at ``stage_rig.follicle.position``, the
shaft along +y, the pole position is the stage position, the pole radius
``stage_rig.pole.radius``. Going from one side of the whisker to the other, the pole travels
around the whisker tip.
"""

from __future__ import annotations

import json
import math
import random
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import MISSING, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from whisker_sim.config import RobotConfig
from xy_stage.controller import GoalState, StageController, StageGoal
from xy_stage.limits import StageLimits, load_stage_limits
from xy_stage.mi import ONSET, ContactDetector

DIRECTIONS = (1, -1)


# --------------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class StageGeometry:
    """Where the whisker is in the stage frame [m]: base (x, y), length along +y; pole radius."""

    whisker_base: tuple[float, float]
    whisker_length: float
    pole_radius: float
    home: tuple[float, float]

    @classmethod
    def from_robot_config(cls, config: RobotConfig | None = None) -> StageGeometry:
        """The stage rig's geometry (default: whisker_sim's ``robot.yaml``)."""
        if config is None:
            from whisker_sim.config import load_robot_config

            config = load_robot_config()
        rig = config.stage_rig
        base = rig.follicle.position
        home = rig.stage.home
        return cls((base[0], base[1]), rig.whisker.length, rig.pole.radius, (home[0], home[1]))

    def contact_y(self, radial_distance: float) -> float:
        """Stage y at which the pole axis crosses the whisker at ``radial_distance`` from the base."""
        return self.whisker_base[1] + radial_distance

    def side(self, x: float) -> int:
        """+1 if ``x`` is on the +x side of the whisker, -1 otherwise."""
        return 1 if x > self.whisker_base[0] else -1


@dataclass(frozen=True)
class TrialProtocol:
    """Timing and distances of one trial."""

    duration: float = 4.0  # [s] record length (Evans 2010: 4 s)
    start_gap: float = 0.010  # [m] pole surface to resting whisker at the start
    overrun: float = 0.060  # [m] approach target beyond the whisker line
    settle_time: float = 0.4  # [s] with the pole at the start, before the record
    tip_margin: float = 0.020  # [m] clearance beyond the tip when going around the whisker
    mirror_axes: tuple[int, ...] = (0,)  # Hall axes reflected for -x trials (x: bending toward +x)

    def __post_init__(self) -> None:
        for f in ('duration', 'start_gap', 'overrun', 'settle_time', 'tip_margin'):
            value = getattr(self, f)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'TrialProtocol.{f} must be > 0, got {value!r}')


@dataclass(frozen=True)
class ControlSettings:
    """Stage controller and MI detector settings (defaults: the nodes' defaults.yaml)."""

    duty_cycle: float
    command_latency: float
    settle_timeout: float
    threshold: float
    baseline_samples: int
    release_fraction: float
    release_samples: int
    retract_distance: float

    @classmethod
    def from_defaults(cls, **overrides: Any) -> ControlSettings:
        """The ``xy_stage`` and ``mi_controller`` defaults of config/defaults.yaml, with overrides."""
        from whisker_common.package_files import load_defaults

        stage = load_defaults('xy_stage', 'xy_stage')
        mi = load_defaults('xy_stage', 'mi_controller')
        values = {f.name: (stage if f.name in stage else mi)[f.name] for f in fields(cls)}
        unknown = set(overrides) - set(values)
        if unknown:
            raise TypeError(f'unknown control settings {sorted(unknown)}; known: {sorted(values)}')
        values.update(overrides)
        ints = ('baseline_samples', 'release_samples')
        settings: dict[str, Any] = {k: int(v) if k in ints else float(v) for k, v in values.items()}
        return cls(**settings)


# ---------------------------------------------------------------------------- the grid
@dataclass(frozen=True)
class TrialSpec:
    """One trial of a grid: radial distance [m], speed [m/s], direction (+1/-1 in x), repeat, seed.

    ``session_trial``: the trial's position in its repeat, which is one recording session (its
    trial draws are the session's draws at that position, :func:`draw_trial`).
    """

    index: int
    radial_distance: float
    speed: float
    direction: int
    repeat: int
    seed: int
    session_trial: int = 0


@dataclass(frozen=True)
class TrialGrid:
    """Radial distances [m] x speeds [m/s] x directions x repeats."""

    radial_distances: tuple[float, ...]
    speeds: tuple[float, ...]
    directions: tuple[int, ...] = DIRECTIONS
    repeats: int = 2

    def __post_init__(self) -> None:
        if not self.radial_distances or not self.speeds:
            raise ValueError('TrialGrid needs at least one radial distance and one speed')
        if any(d not in DIRECTIONS for d in self.directions) or not self.directions:
            raise ValueError(f'TrialGrid directions must be +1 and/or -1, got {self.directions}')
        if int(self.repeats) < 1:
            raise ValueError(f'TrialGrid repeats must be >= 1, got {self.repeats}')
        for name in ('radial_distances', 'speeds'):
            values = getattr(self, name)
            if not all(math.isfinite(x) and x > 0 for x in values):
                raise ValueError(f'TrialGrid {name} must be finite and > 0, got {values}')

    @classmethod
    def paper(cls) -> TrialGrid:
        """Evans et al. 2010: r = 80..180 mm (101, 1 mm) x v = 36..216 mm/s (26, 7.2 mm/s) x 2 x 2."""
        return cls.from_ranges((0.080, 0.180), 101, (0.036, 0.216), 26)

    @classmethod
    def from_ranges(
        cls,
        radial_range: Sequence[float],
        radial_count: int,
        speed_range: Sequence[float],
        speed_count: int,
        *,
        directions: Iterable[int] = DIRECTIONS,
        repeats: int = 2,
    ) -> TrialGrid:
        """Evenly spaced values, both ends included (``numpy.linspace``)."""
        r = np.linspace(float(radial_range[0]), float(radial_range[1]), int(radial_count))
        v = np.linspace(float(speed_range[0]), float(speed_range[1]), int(speed_count))
        return cls(
            tuple(float(np.round(x, 9)) for x in r),
            tuple(float(np.round(x, 9)) for x in v),
            tuple(int(d) for d in directions),
            int(repeats),
        )

    def __len__(self) -> int:
        return len(self.radial_distances) * len(self.speeds) * len(self.directions) * self.repeats

    @property
    def trials_per_repeat(self) -> int:
        return len(self) // self.repeats

    def trials(self, *, seed: int = 0, shuffle: bool = True) -> list[TrialSpec]:
        """Every trial, each with its own simulator seed: repeat after repeat (each one recording
        session, as the paper performed the experiment twice), the trials of a repeat randomly
        interleaved as in the paper.

        The order and seeds depend only on the grid and ``seed``, so a run can be resumed or
        split (``trials[i::n]``) reproducibly. A trial's seed depends on its grid values and
        repeat only, not on the order.
        """
        per_repeat = [(r, v, d) for r in self.radial_distances for v in self.speeds for d in self.directions]
        rng = random.Random(seed)
        specs: list[TrialSpec] = []
        for repeat in range(self.repeats):
            order = list(range(len(per_repeat)))
            if shuffle:
                rng.shuffle(order)
            for position, k in enumerate(order):
                specs.append(
                    TrialSpec(
                        len(specs),
                        *per_repeat[k],
                        repeat,
                        seed=seed * 1_000_003 + repeat * len(per_repeat) + k,
                        session_trial=position,
                    )
                )
        return specs


# --------------------------------------------------------------------------- the record
@dataclass(frozen=True)
class TrialDraws:
    """What the simulated robot drew for one trial (``WhiskerSimulator.begin_trial``).

    The nominal values (no variability) are the defaults.
    """

    friction_factor: float = 1.0  # contact friction relative to nominal
    latency_delta: float = 0.0  # [s] added to the controller's command latency
    duty_cycle_phase: float = 0.0  # fraction of a duty cycle (0..1) the controller's first tick is late
    follicle_factor: float = 1.0  # the follicle's stiffness relative to the robot's (its creep)


@dataclass
class TrialRecord:
    """One trial's data. Arrays are per sample at the Hall rate; -x trials are converted (mirrored).

    ``hall`` (n, 2) [V] both axes of the watched whisker; ``deflection`` (n, 2) [rad] its
    noise-free base bending (direct path only, else NaN); ``stage`` (n, 2) [m] measured pole
    position (not converted); ``resting`` (2,) [V] the resting output estimated before the
    record. Indices count samples from the record start; -1 where the event did not happen.
    ``command_latency`` is the latency the controller ran the trial with (the configured one plus
    the trial's ``latency_delta``, never below 0); ``latency_delta``, ``duty_cycle_phase`` and
    ``friction_factor`` and ``follicle_factor`` are the trial's draws (:class:`TrialDraws`).
    """

    radial_distance: float
    speed: float
    direction: int
    repeat: int
    seed: int
    sample_period: float
    hall: np.ndarray
    resting: np.ndarray
    stage: np.ndarray
    deflection: np.ndarray
    onset_index: int
    retract_index: int
    peak_index: int
    peak_magnitude: float  # [V] max of sqrt(dx^2 + dy^2) relative to ``resting``
    peak_deflection: float  # [rad] max noise-free base bending magnitude (NaN if unknown)
    threshold: float
    command_latency: float
    mirrored: bool = False
    # The whisker slipped past the pole before the pole started back (ground truth contact of the
    # simulator; see slipped_before_reversal). The retraction then drags it back from the far side.
    slipped: bool = False
    latency_delta: float = 0.0
    duty_cycle_phase: float = 0.0
    friction_factor: float = 1.0
    follicle_factor: float = 1.0

    def magnitude(self) -> np.ndarray:
        """Deflection magnitude [V] of every sample relative to the resting output."""
        d = self.hall - self.resting
        magnitude: np.ndarray = np.hypot(d[:, 0], d[:, 1])
        return magnitude

    def aligned(self, half_window: int = 325) -> np.ndarray:
        """The (2 * half_window + 1, 2) samples centred on the peak (Evans: +/-325 ms), edge-padded."""
        idx = np.clip(
            np.arange(self.peak_index - half_window, self.peak_index + half_window + 1), 0, len(self.hall) - 1
        )
        return self.hall[idx]


PEAK_SEARCH_S = 0.5  # [s] after the onset in which a trial's peak is searched (= template_classifier peak_search_s)


def finish_record(
    *,
    spec: TrialSpec,
    hall: np.ndarray,
    resting: np.ndarray,
    stage: np.ndarray,
    deflection: np.ndarray,
    onset_index: int,
    retract_index: int,
    sample_period: float,
    quantisation: float,
    threshold: float,
    command_latency: float,
    mirror_axes: Sequence[int] = (0,),
    in_contact: np.ndarray | None = None,
    draws: TrialDraws | None = None,
) -> TrialRecord:
    """Convert a -x trial, find its peak, and build the record (shared by the direct and ROS paths).

    The peak is the largest deflection within PEAK_SEARCH_S of the contact onset, the window the
    template classifier node searches online (its ``peak_search_s``), so that offline records
    and the online classifier align a trial at the same sample. Without an onset: the largest
    deflection of the record.
    """
    mirrored = spec.direction < 0
    hall, deflection, resting = reflect_streams(
        hall, deflection, resting, quantisation=quantisation, mirror_axes=mirror_axes if mirrored else ()
    )
    d = hall - resting
    mag = np.hypot(d[:, 0], d[:, 1])
    if onset_index >= 0:
        end = min(len(mag), int(onset_index) + max(1, round(PEAK_SEARCH_S / sample_period)))
        peak = int(onset_index) + int(np.argmax(mag[int(onset_index) : end]))
    else:
        peak = int(np.argmax(mag))
    bend = np.hypot(deflection[:, 0], deflection[:, 1])
    peak_bend = float(np.nanmax(bend)) if np.any(np.isfinite(bend)) else math.nan
    draws = draws or TrialDraws()
    return TrialRecord(
        spec.radial_distance,
        spec.speed,
        spec.direction,
        spec.repeat,
        spec.seed,
        sample_period,
        hall.astype(np.float32),
        resting,
        stage.astype(np.float32),
        deflection.astype(np.float32),
        int(onset_index),
        int(retract_index),
        peak,
        float(mag[peak]),
        peak_bend,
        float(threshold),
        float(command_latency),
        mirrored,
        slipped_before_reversal(in_contact, stage, spec.direction, onset_index),
        float(draws.latency_delta),
        float(draws.duty_cycle_phase),
        float(draws.friction_factor),
        float(draws.follicle_factor),
    )


def reflect_streams(
    hall: np.ndarray,
    deflection: np.ndarray,
    resting: np.ndarray,
    *,
    quantisation: float,
    mirror_axes: Sequence[int] = (0,),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Float copies of ``(hall, deflection, resting)``, reflected on ``mirror_axes`` (none: copies only).

    Hall values reflect about the resting output rounded to the ADC step, so they stay on the
    ADC grid; the bending changes sign. The rounded resting output is the same before and after
    (round(2 k - r) = k for k = round(r)), so reflecting twice gives the input back: the same
    function mirrors a -x trial (:func:`finish_record`) and undoes it (:func:`unmirrored_streams`).
    """
    hall = np.asarray(hall, dtype=float).copy()
    deflection = np.asarray(deflection, dtype=float).copy()
    resting = np.asarray(resting, dtype=float).copy()
    if mirror_axes:
        rest_q = np.round(resting / quantisation) * quantisation if quantisation > 0 else resting.copy()
        for axis in mirror_axes:
            hall[:, axis] = 2.0 * rest_q[axis] - hall[:, axis]
            deflection[:, axis] = -deflection[:, axis]
            resting[axis] = 2.0 * rest_q[axis] - resting[axis]
    return hall, deflection, resting


def unmirrored_streams(
    rec: TrialRecord, *, quantisation: float, mirror_axes: Sequence[int] = (0,)
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(hall, deflection, resting)`` of ``rec`` as the simulator produced them: a mirrored (-x)
    record's reflection undone (exact up to float32 rounding), an unmirrored record's as they are."""
    return reflect_streams(
        rec.hall,
        rec.deflection,
        rec.resting,
        quantisation=quantisation,
        mirror_axes=mirror_axes if rec.mirrored else (),
    )


SLIP_SAMPLES = 5


def slipped_before_reversal(in_contact: np.ndarray | None, stage: np.ndarray, direction: int, onset_index: int) -> bool:
    """True if, after the onset and before the pole starts moving back, contact was lost for at
    least SLIP_SAMPLES consecutive samples: the whisker slipped past the pole."""
    if in_contact is None or onset_index < 0:
        return False
    step = np.diff(np.asarray(stage, dtype=float)[:, 0]) * direction
    back = np.nonzero(step[onset_index:] < -1e-7)[0]
    end = onset_index + int(back[0]) + 1 if len(back) else len(in_contact)
    lost = ~np.asarray(in_contact[onset_index:end], dtype=bool)
    run = 0
    for value in lost:
        run = run + 1 if value else 0
        if run >= SLIP_SAMPLES:
            return True
    return False


# ------------------------------------------------------------------------ paths of the pole
def start_position(spec: TrialSpec, geometry: StageGeometry, protocol: TrialProtocol) -> tuple[float, float]:
    """Pole position at the start of a trial: ``start_gap`` beside the whisker, on the side it comes from."""
    offset = protocol.start_gap + geometry.pole_radius
    return (geometry.whisker_base[0] - spec.direction * offset, geometry.contact_y(spec.radial_distance))


def approach_target(spec: TrialSpec, geometry: StageGeometry, protocol: TrialProtocol) -> tuple[float, float]:
    """Where the approach move is aimed: ``overrun`` past the whisker line (MI retracts before)."""
    return (geometry.whisker_base[0] + spec.direction * protocol.overrun, geometry.contact_y(spec.radial_distance))


def route(
    start: Sequence[float], goal: Sequence[float], geometry: StageGeometry, protocol: TrialProtocol
) -> list[tuple[float, float]]:
    """Waypoints from ``start`` to ``goal`` that keep the pole off the whisker.

    A straight line is used unless it would cross the whisker line (x = base x) within the
    whisker's length plus the margin; then the pole goes around the tip.
    """
    (x0, y0), (x1, y1) = (float(start[0]), float(start[1])), (float(goal[0]), float(goal[1]))
    by = geometry.whisker_base[1]
    clear = geometry.whisker_length + protocol.tip_margin + geometry.pole_radius
    if geometry.side(x0) == geometry.side(x1) or min(y0, y1) - by > clear:
        return [(x1, y1)]
    y_clear = by + clear
    return [(x0, y_clear), (x1, y_clear), (x1, y1)]


# ---------------------------------------------------------------------------- direct path
class DirectStage:
    """A :class:`StageController` driving ``WhiskerSimulator``'s stage, in batches of samples.

    The controller acts only at its duty-cycle ticks: there it takes the measured position,
    starts the commands that are due and issues a setpoint; between two ticks nothing it does
    changes (:meth:`StageController.acts_at`). Most ticks are quiet besides
    (:meth:`StageController.quiet_at`: nothing due, no goal to check against the measured
    position), so their setpoints do not depend on the plant and can be computed ahead. One
    :meth:`step` therefore ticks the controller at the current sample (with the measured
    position), then ahead through the quiet ticks that follow, and steps the simulator up to
    the next tick that is not quiet in one ``step_samples`` call carrying those setpoints
    (``stage_setpoints``): the samples are bit for bit those of single steps, and every tick
    that changes something (a goal starts, is reached or fails) comes at the start of a batch,
    with the stage measured there, as sample by sample.

    A caller that may give a command between batches (the MI retraction, issued at the end of
    the sample that crossed the threshold) says so (``commands=True``): the batch then also ends
    before the first tick such a command, issued after the batch's first sample, could reach
    (the latency; with no latency the batches go from tick to tick). ``batched=False`` steps one
    sample at a time and ticks the controller at every sample: the reference the batches are
    tested against. (The one thing the two keep apart: sample by sample the controller is given
    the measured position at every sample, batched at each batch's first; between ticks it
    enters only the final position a goal preempted by a new command reports, no record.)

    ``first_tick_delay`` [s]: the controller's first duty-cycle tick comes that long after now
    (at the first sample from then on), so its duty cycle runs at that phase; until then the
    stage holds its last setpoint.
    """

    MAX_BATCH = 2000  # samples: bounds the simulator's buffers for one batch

    def __init__(
        self,
        sim: Any,
        limits: StageLimits,
        settings: ControlSettings,
        *,
        latency: float,
        first_tick_delay: float = 0.0,
        batched: bool = True,
    ) -> None:
        self.sim = sim
        self.batched = bool(batched)
        self.controller = StageController(
            limits, duty_cycle=settings.duty_cycle, latency=latency, settle_timeout=settings.settle_timeout
        )
        self.controller.measure(*sim.stage_position)
        self._first_tick = float(sim.time) + float(first_tick_delay)
        self._duty_samples = max(1, round(settings.duty_cycle / sim.sample_period))

    def step(self, limit: int | None = None, *, until: StageGoal | None = None, commands: bool = False) -> np.ndarray:
        """Advance from now to the next tick that is not quiet, at most ``limit`` samples (>= 1).

        The current sample's controller part comes first (at a tick a new setpoint goes to the
        sim), then the quiet ticks ahead, then the physics. If the first tick finished the goal
        ``until``, only this sample is stepped: a loop waiting for the goal stops where it would
        sample by sample. ``commands``: the caller may command the controller after the batch.
        Returns the Hall volts (m, W, 2) of the m samples stepped.
        """
        ticked = self._control()
        if not self.batched or (until is not None and until.done):
            one: np.ndarray = self.sim.step_samples(1)
            return one
        cap = self.MAX_BATCH if limit is None else max(1, min(int(limit), self.MAX_BATCH))
        m, setpoints = self._tick_ahead(cap, self._duty_samples if ticked else 1, commands=commands)
        batch: np.ndarray = self.sim.step_samples(m, stage_setpoints=setpoints)
        return batch

    def _tick_ahead(
        self, cap: int, guess: int, *, commands: bool
    ) -> tuple[int, list[tuple[int, float, float, float, float]]]:
        """Tick the controller ahead through the quiet ticks of the next ``cap`` samples (the
        first one searched from ``guess``); returns the batch length (the offset of the first
        tick that is not quiet, or that a command after the batch's first sample could reach;
        at most ``cap``) and those ticks' setpoints ``(offset, x, y, vx, vy)``."""
        time_after = self.sim.time_after
        earliest = time_after(1) if commands else math.inf  # stamp of a command after the batch
        setpoints: list[tuple[int, float, float, float, float]] = []
        # Bound once: this loop runs once per duty cycle of the whole trial.
        controller, next_tick, duty = self.controller, self._next_tick, self._duty_samples
        quiet_at, takes_effect_by, tick = controller.quiet_at, controller.takes_effect_by, controller.tick
        m = next_tick(0, guess)
        while m < cap:
            t = time_after(m)
            if not quiet_at(t) or takes_effect_by(earliest, t):
                return m, setpoints
            setpoint = tick(t)[0]
            setpoints.append((m, setpoint.x, setpoint.y, setpoint.vx, setpoint.vy))
            m = next_tick(m, m + duty)
        return cap, setpoints

    def batches(self, n: int) -> Iterator[tuple[int, np.ndarray]]:
        """Step ``n`` samples in batches (no commands in between); yields each batch's first
        index (0 at now) and its Hall volts (m, W, 2)."""
        k = 0
        while k < n:
            hall = self.step(n - k)
            yield k, hall
            k += len(hall)

    def _next_tick(self, after: int, guess: int) -> int:
        """The first sample offset beyond ``after`` at which the controller ticks (searched from
        ``guess``: whether a sample ticks is monotone in its time)."""
        ticks_at, time_after = self._ticks_at, self.sim.time_after
        m = max(after + 1, guess)
        if ticks_at(time_after(m)):
            while m - 1 > after and ticks_at(time_after(m - 1)):
                m -= 1
        else:
            m += 1
            while not ticks_at(time_after(m)):
                m += 1
        return m

    def _ticks_at(self, t: float) -> bool:
        """Whether the controller acts at a sample of time ``t``."""
        return not t < self._first_tick - 1e-9 and self.controller.acts_at(t)

    def _control(self) -> bool:
        """The controller's part of the current sample: once its duty cycle has started, it takes
        the measured position and ticks; a new setpoint goes to the simulator. True if it acted."""
        t = self.sim.time
        if t < self._first_tick - 1e-9:  # the duty cycle has not started yet
            return False
        self.controller.measure(*self.sim.stage_position)
        setpoint, _ = self.controller.tick(t)
        if setpoint.t != t:
            return False
        self.sim.set_stage_setpoint(setpoint.x, setpoint.y, setpoint.vx, setpoint.vy)
        return True

    def move(self, waypoints: Iterable[Sequence[float]], *, speed: float, timeout: float = 10.0) -> None:
        """Go through ``waypoints`` (blocking in sim time); RuntimeError with the reason if a move
        fails. The timeout is checked at each batch's start."""
        for x, y in waypoints:
            goal = self.controller.submit(x, y, speed, stamp=self.sim.time)
            t_end = self.sim.time + timeout
            while not goal.done:
                if self.sim.time > t_end:
                    raise RuntimeError(f'stage move to ({x:.4f}, {y:.4f}) m not done after {timeout} s')
                self.step(until=goal)
            if goal.state is not GoalState.REACHED:
                raise RuntimeError(f'stage move to ({x:.4f}, {y:.4f}) m failed: {goal.reason}')


def draw_trial(sim: Any) -> TrialDraws:
    """Begin a trial of the simulator's session: its draws.

    Call it right after the trial's ``sim.reset(seed=spec.seed)``: the reset restarts the
    session's per-trial streams keyed by that seed, so a trial's draws depend on its seed and
    session alone, whichever trials ran before in this process (shards and resumed runs give the
    same trials). A simulator without ``begin_trial`` (a stand-in) has no variability: the
    nominal draws.
    """
    begin = getattr(sim, 'begin_trial', None)
    if begin is None:
        return TrialDraws()
    d = begin()
    return TrialDraws(
        float(d['friction_factor']),
        float(d['latency_delta']),
        float(d['duty_cycle_phase']),
        float(d.get('follicle_factor', 1.0)),
    )


def trial_latency(settings: ControlSettings, draws: TrialDraws) -> float:
    """The command latency of a trial [s]: the configured one plus the trial's change, never below 0."""
    return max(0.0, settings.command_latency + draws.latency_delta)


def run_trial(
    spec: TrialSpec,
    *,
    sim: Any,
    settings: ControlSettings | None = None,
    protocol: TrialProtocol | None = None,
    geometry: StageGeometry | None = None,
    limits: StageLimits | None = None,
    whisker: int = 0,
    batched: bool = True,
) -> TrialRecord:
    """Run one trial on a ROS-free ``WhiskerSimulator`` of the stage rig and return its record.

    The trial's draws (:func:`draw_trial`) apply: the latency change to the controller's command
    latency (the approach and the retraction), the duty-cycle phase to the controller's first
    tick, the stage error and friction inside the simulator. The simulator is stepped in batches
    from one controller tick that changes something to the next (:class:`DirectStage`; before
    the MI onset, batches also end within the latency of their first sample, so the retraction
    reaches the tick it would sample by sample); ``batched=False`` steps it sample by sample,
    to the same record. The steps: the placement (:func:`_place_pole`), the resting output
    (:func:`_resting_output`), the recording (:func:`_record_trial`).
    """
    settings = settings or ControlSettings.from_defaults()
    protocol = protocol or TrialProtocol()
    geometry = geometry or StageGeometry.from_robot_config()
    limits = limits or load_stage_limits()
    sim.reset(seed=spec.seed)
    draws = draw_trial(sim)
    latency = trial_latency(settings, draws)
    _place_pole(sim, spec, settings, protocol, geometry, limits, batched=batched)
    stage = DirectStage(
        sim,
        limits,
        settings,
        latency=latency,
        first_tick_delay=draws.duty_cycle_phase * settings.duty_cycle,
        batched=batched,
    )
    resting = _resting_output(stage, settings, protocol, whisker)
    recording = _record_trial(stage, spec, settings, protocol, geometry, resting=resting, whisker=whisker)
    return finish_record(
        spec=spec,
        hall=recording.hall,
        resting=resting,
        stage=recording.stage,
        deflection=recording.deflection,
        onset_index=recording.onset_index,
        retract_index=recording.retract_index,
        sample_period=sim.sample_period,
        quantisation=_quantisation(sim),
        threshold=settings.threshold,
        command_latency=latency,
        mirror_axes=protocol.mirror_axes,
        in_contact=recording.in_contact,
        draws=draws,
    )


@dataclass
class _Recording:
    """One trial's samples of the recorded whisker as :func:`_record_trial` fills them."""

    hall: np.ndarray  # (n, 2) [V]
    deflection: np.ndarray  # (n, 2) [rad]
    stage: np.ndarray  # (n, 2) [m]
    in_contact: np.ndarray  # (n,) bool
    onset_index: int = -1  # the MI onset's sample (-1: none yet)
    retract_index: int = -1  # the sample at which the retraction started (-1: not yet)


def _place_pole(
    sim: Any,
    spec: TrialSpec,
    settings: ControlSettings,
    protocol: TrialProtocol,
    geometry: StageGeometry,
    limits: StageLimits,
    *,
    batched: bool,
) -> None:
    """Move the pole to the trial's start position (:func:`start_position`, along :func:`route`).

    Placement is set-up, not part of the experiment: no latency, top speed."""
    placer = DirectStage(sim, limits, settings, latency=0.0, batched=batched)
    start = start_position(spec, geometry, protocol)
    placer.move(route(sim.stage_position, start, geometry, protocol), speed=limits.max_speed)


def _resting_output(stage: DirectStage, settings: ControlSettings, protocol: TrialProtocol, whisker: int) -> np.ndarray:
    """The whisker's resting Hall output (2,) [V]: the settle time (at least the baseline) stepped
    with the stage at rest, then the mean of the last ``baseline_samples``."""
    settle = max(round(protocol.settle_time / stage.sim.sample_period), settings.baseline_samples)
    rest = np.concatenate([h[:, whisker] for _, h in stage.batches(settle)])[-settings.baseline_samples :]
    resting: np.ndarray = rest.mean(axis=0)
    return resting


def _record_trial(
    stage: DirectStage,
    spec: TrialSpec,
    settings: ControlSettings,
    protocol: TrialProtocol,
    geometry: StageGeometry,
    *,
    resting: np.ndarray,
    whisker: int,
) -> _Recording:
    """Record ``protocol.duration`` of the trial: the approach is commanded at the start, then
    the simulator steps in batches, each batch's readings of ``whisker`` are stored, and until
    the MI onset each batch is searched for it (:func:`_retract_at_onset`)."""
    sim = stage.sim
    detector = ContactDetector(
        threshold=settings.threshold,
        baseline_samples=settings.baseline_samples,
        release_fraction=settings.release_fraction,
        release_samples=settings.release_samples,
        resting=tuple(resting),
    )
    n = round(protocol.duration / sim.sample_period)
    rec = _Recording(np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2)), np.zeros(n, dtype=bool))
    stage.controller.submit(*approach_target(spec, geometry, protocol), spec.speed, stamp=sim.time)
    retract_goal: StageGoal | None = None
    k = 0
    while k < n:
        volts = stage.step(n - k, commands=rec.onset_index < 0)
        m = len(volts)
        h = volts[:, whisker]
        readings = sim.batch_readings()
        rec.hall[k : k + m] = h
        rec.deflection[k : k + m] = readings.base_deflection[:, whisker]
        rec.stage[k : k + m] = readings.stage_position
        rec.in_contact[k : k + m] = readings.in_contact[:, whisker]
        # Goals change state only at ticks, and a batch starts at one: the retraction started here.
        if rec.retract_index < 0 and retract_goal is not None and retract_goal.state is not GoalState.PENDING:
            rec.retract_index = k
        if rec.onset_index < 0:
            retract_goal = _retract_at_onset(stage, detector, rec, h, k, settings, spec.direction)
        k += m
    return rec


def _retract_at_onset(
    stage: DirectStage,
    detector: ContactDetector,
    rec: _Recording,
    h: np.ndarray,
    k: int,
    settings: ControlSettings,
    direction: int,
) -> StageGoal | None:
    """MI: the first sample at the threshold among the batch ``h`` (m, 2) of samples ``k`` on
    (just stepped); the retraction is commanded as it ends, ``retract_distance`` back along
    ``direction`` from the stage position there. Sets ``rec.onset_index``; returns the
    retraction goal, None without an onset in the batch."""
    sim = stage.sim
    m = len(h)
    events = detector.update(h, first_index=k, first_time=sim.time_after(1 - m), sample_period=sim.sample_period)
    onset = next((e.sample_index for e in events if e.kind == ONSET), -1)
    if onset < 0:
        return None
    rec.onset_index = onset
    back = rec.stage[onset] - settings.retract_distance * np.array([direction, 0.0])
    return stage.controller.retract(*back, stamp=sim.time_after(onset + 1 - (k + m)))


def _quantisation(sim: Any) -> float:
    """The simulator's ADC step [V]; 0 for a stand-in without a robot config."""
    config = getattr(sim, 'config', None)
    return 0.0 if config is None else float(config.stage_rig.hall.quantisation)


def run_trials(
    grid: TrialGrid | Sequence[TrialSpec], *, sim: Any = None, seed: int = 0, progress: bool = False, **kwargs: Any
) -> list[TrialRecord]:
    """Run every trial of ``grid`` (or a list of specs) on the direct path; returns the records.

    ``sim`` defaults to a new stage-rig ``WhiskerSimulator``; ``kwargs`` go to :func:`run_trial`.
    """
    specs = grid.trials(seed=seed) if isinstance(grid, TrialGrid) else list(grid)
    if sim is None:
        from whisker_sim.simulator import WhiskerSimulator

        sim = WhiskerSimulator(rig='stage', object_name='pole', seed=seed)
    kwargs.setdefault('settings', ControlSettings.from_defaults())
    kwargs.setdefault('geometry', StageGeometry.from_robot_config(getattr(sim, 'config', None)))
    kwargs.setdefault('limits', load_stage_limits(getattr(sim, 'config', None)))
    iterator: Iterable[TrialSpec] = specs
    if progress:
        from tqdm import tqdm

        iterator = tqdm(specs, desc='trials', unit='trial')
    return [run_trial(spec, sim=sim, **kwargs) for spec in iterator]


# ------------------------------------------------------------------------------ storage
_ARRAYS = ('hall', 'resting', 'stage', 'deflection')


def save_records(
    path: str | Path, records: Sequence[TrialRecord], *, metadata: Mapping[str, Any] | None = None
) -> Path:
    """Write records to one ``.npz``: stacked arrays plus per-trial labels and a JSON metadata string."""
    if not records:
        raise ValueError('save_records: no records')
    path = Path(path)
    out: dict[str, Any] = {name: np.stack([getattr(r, name) for r in records]) for name in _ARRAYS}
    for f in fields(TrialRecord):
        if f.name in _ARRAYS:
            continue
        out[f.name] = np.array([getattr(r, f.name) for r in records])
    out['metadata'] = np.array(json.dumps(dict(metadata or {}), default=str))
    np.savez_compressed(path, **out)
    return path


def load_records(path: str | Path) -> tuple[list[TrialRecord], dict[str, Any]]:
    """Read an ``.npz`` written by :func:`save_records`; returns (records, metadata)."""
    with np.load(Path(path), allow_pickle=False) as data:
        # Fields with a default (added later) may be absent from older files: they take the default.
        required = [f.name for f in fields(TrialRecord) if f.default is MISSING]
        missing = [n for n in required if n not in data]
        if missing:
            raise KeyError(f'{path}: not a trial record file, missing {missing}')
        names = [f.name for f in fields(TrialRecord) if f.name in data]
        cols = {n: data[n] for n in names}
        metadata = json.loads(str(data['metadata'])) if 'metadata' in data else {}
    records = []
    for i in range(len(cols['radial_distance'])):
        kw = {n: (cols[n][i] if n in _ARRAYS else cols[n][i].item()) for n in names}
        records.append(TrialRecord(**kw))
    return records, metadata
