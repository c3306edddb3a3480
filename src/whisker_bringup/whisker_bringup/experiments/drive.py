"""Drive the simulator core as the node graph would, and record it: the G1 sweep.

:class:`GraphStepper` is the ``sim`` node's stepping loop and the ``whisk_generator``'s
pattern without ROS: per batch of ``samples_per_message`` 1 kHz samples it evaluates the whisk
command track at the sample times and steps the batch with the actuator angle set before each
sample (``step_samples(n, whisk_angles=...)``), then hands the
batch to a sink with everything the graph would publish at that moment (the
``whiskers/deflection`` message stamped with its first sample's time, ``sim/ground_truth`` and
``arm/pose`` at their rates, and the whisk cycle events the pattern generator emits when it sees
the new clock). Trajectories from the pattern reach the command track through
:func:`whisker_sim.whisk_command.parse_trajectory`, as they reach the sim node, so whisking is
the same waveform, to the sample, as in the graph; each parsed cycle passes through
``WhiskerSimulator.vary_whisk`` (the per-whisk amplitude and timing jitter of the robot's
whisking motors; identity on the ideal profile), as in the sim node.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from whisker_common.package_files import load_defaults
from whisker_sim import messages
from whisker_sim.messages import cycle_message
from whisker_sim.whisk_command import WHOLE_ROW_JOINT, WhiskCommand, parse_trajectory
from whisker_sim.whisk_pattern import NS_PER_S, EventKind, WhiskParameters, WhiskPattern

SIM_FRAMES = {'g1': 'head', 'stage': 'table'}


def rate_period(rate_hz: float, sample_period: float) -> int:
    """Samples between two messages of a topic published at ``rate_hz`` (0: never), as the sim node."""
    return 0 if rate_hz <= 0.0 else max(1, round(1.0 / (rate_hz * sample_period)))


def due(period: int, first: int, end: int) -> bool:
    """True if a multiple of ``period`` lies in the sample interval (first, end]."""
    return period > 0 and end // period > first // period


@dataclass(frozen=True)
class GraphRates:
    """The sim node's publication settings (its defaults.yaml unless given)."""

    samples_per_message: int
    ground_truth_rate: float
    arm_pose_rate: float
    world_frame: str

    @classmethod
    def sim_defaults(cls) -> GraphRates:
        p = load_defaults('whisker_sim', 'sim')
        return cls(
            int(p['samples_per_message']),
            float(p['ground_truth_rate']),
            float(p['arm_pose_rate']),
            str(p['world_frame']),
        )


def whisk_parameters(overrides: dict | None = None) -> WhiskParameters:
    """The whisk generator's default waveform (whisker_sim defaults.yaml) with non-null overrides."""
    p = load_defaults('whisker_sim', 'whisk_generator')
    values = {k: float(p[k]) for k in ('frequency', 'amplitude', 'setpoint', 'protraction_fraction')}
    for key, value in (overrides or {}).items():
        if key not in values:
            raise ValueError(f'unknown whisking parameter {key!r}; known: {sorted(values)}')
        if value is not None:
            values[key] = float(value)
    return WhiskParameters(**values)


Sink = Callable[[str, object, int], None]


class GraphStepper:
    """Steps ``sim`` in batches and passes ``(topic, message, log_time_ns)`` to ``sink``."""

    def __init__(self, sim, *, rates: GraphRates, sink: Sink | None, angle_limits: tuple[float, float]) -> None:
        self.sim = sim
        self.rates = rates
        self.sink = sink
        self.angle_limits = angle_limits
        self.period_ns = round(sim.sample_period * NS_PER_S)
        self.names = list(sim.whisker_names)
        self.frame = SIM_FRAMES.get(sim.rig, rates.world_frame)
        self.truth_period = rate_period(rates.ground_truth_rate, sim.sample_period)
        self.arm_period = rate_period(rates.arm_pose_rate, sim.sample_period)
        self.command = WhiskCommand(len(self.names), initial_angle=0.0)
        self.pattern: WhiskPattern | None = None
        self.last_cycle: int | None = None  # events of later cycles are not passed on
        self.cycles_ended = 0

    @property
    def now_ns(self) -> int:
        return self.sim.sample_index * self.period_ns

    def hold(self, angle: float) -> None:
        """Command a constant whisk angle (no pattern) from now on."""
        self.command = WhiskCommand(len(self.names), initial_angle=float(angle))
        self.pattern = None

    def start_whisking(self, params: WhiskParameters, *, cycles: int | None, point_period_ns: int) -> None:
        """Start the open-loop pattern now (cycle 0 starts at once, from the angle held now)."""
        self.pattern = WhiskPattern(params, mode='open_loop', point_period_ns=point_period_ns, start_delay_ns=0)
        self.last_cycle = None if cycles is None else cycles - 1
        self.cycles_ended = 0
        self._advance_pattern(self.now_ns)

    def _advance_pattern(self, now_ns: int) -> None:
        events, trajectories = self.pattern.update(now_ns)
        for traj in trajectories:
            parsed = parse_trajectory(
                [WHOLE_ROW_JOINT],
                self.names,
                traj.stamp_ns,
                traj.offsets_ns.tolist(),
                traj.angles[:, None].tolist(),
                now_ns=now_ns,
                angle_limits=self.angle_limits,
            )
            # As the sim node does: the robot's whisking motors play each cycle with its jitter.
            self.command.apply(self.sim.vary_whisk(parsed), now_ns)
        for event in events:
            if self.last_cycle is not None and event.cycle.index > self.last_cycle:
                continue
            if event.kind is EventKind.CYCLE_END:
                self.cycles_ended += 1
            if self.sink is not None:
                self.sink('/whisk/cycle', cycle_message(event), now_ns)

    def advance(self, n: int | None = None) -> np.ndarray:
        """Step one batch (``samples_per_message`` samples unless ``n``); return its Hall volts (n, W, 2)."""
        sim = self.sim
        n = self.rates.samples_per_message if n is None else int(n)
        first = sim.sample_index
        angles = self.command.angles((first + np.arange(n)) * self.period_ns)
        hall = sim.step_samples(n, whisk_angles=angles)
        end = first + n
        end_ns = end * self.period_ns
        if self.sink is not None:
            self.sink(
                '/whiskers/deflection',
                messages.deflection_message(
                    hall,
                    first_sample_index=first,
                    stamp_ns=(first + 1) * self.period_ns,
                    sample_period=sim.sample_period,
                    whisker_names=self.names,
                    frame_id=self.frame,
                ),
                end_ns,
            )
            if sim.rig == 'g1' and due(self.arm_period, first, end):
                self.sink(
                    '/arm/pose',
                    messages.pose_message(sim.head_position, stamp_ns=end_ns, frame_id=self.rates.world_frame),
                    end_ns,
                )
            if due(self.truth_period, first, end):
                self.sink(
                    '/sim/ground_truth',
                    messages.ground_truth_message(
                        sim.ground_truth(), self.names, stamp_ns=end_ns, frame_id=self.rates.world_frame
                    ),
                    end_ns,
                )
        if self.pattern is not None:
            self._advance_pattern(end_ns)
        self.command.prune(end_ns)
        return hall


def settle_at(
    stepper: GraphStepper, target: np.ndarray, speed: float, *, settle_s: float, timeout_s: float = 60.0
) -> None:
    """Move the head to ``target`` and wait there ``settle_s`` (nothing is recorded)."""
    sim = stepper.sim
    sim.set_arm_target(target, speed)
    t_end = sim.time + timeout_s
    while np.linalg.norm(sim.head_position - target) > 1e-6 or np.linalg.norm(sim.head_velocity) > 1e-6:
        if sim.time > t_end:
            raise RuntimeError(f'the head did not reach {target.tolist()} within {timeout_s} s of simulated time')
        stepper.advance()
    t_settled = sim.time + settle_s
    while sim.time < t_settled - 1e-12:
        stepper.advance()
