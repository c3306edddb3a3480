"""Drive the simulator core as the node graph would, and record it: the G1 sweep.

:class:`GraphStepper` is the ``sim`` node's stepping loop and the ``whisk_generator``'s
pattern without ROS: per batch of ``samples_per_message`` 1 kHz samples it evaluates the whisk
command track at the sample times and steps the batch with the actuator angle set before each
sample (``step_samples(n, whisk_angles=...)``), then hands the
batch to a sink with everything the graph would publish at that moment (the
``whiskers/deflection`` message stamped with its first sample's time, ``sim/ground_truth`` and
``arm/pose`` at their rates, and the whisk cycle events the pattern generator emits when it sees
the new clock). Trajectories from the pattern reach the command track through
:func:`whisker_sim.whisk_command.parse_row_trajectory`, as they reach the sim node, so whisking is
the same waveform, to the sample, as in the graph; each parsed cycle passes through
``WhiskerSimulator.vary_whisk`` (the per-whisk amplitude and timing jitter of the robot's
whisking motors; identity on the ideal profile), as in the sim node.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from whisker_common.package_files import load_defaults
from whisker_sim import messages
from whisker_sim.messages import cycle_message
from whisker_sim.stepping import RIG_FRAMES, MessageSlot, RateGate, message_slots
from whisker_sim.whisk_command import WhiskCommand, parse_row_trajectory
from whisker_sim.whisk_pattern import NS_PER_S, EventKind, WhiskParameters, WhiskPattern

if TYPE_CHECKING:
    from whisker_bringup.experiments.video import FilmedSimulator
    from whisker_sim.simulator import WhiskerSimulator


@dataclass(frozen=True)
class GraphRates:
    """The sim node's publication settings (its defaults.yaml unless given)."""

    samples_per_message: int
    ground_truth_rate: float
    arm_pose_rate: float
    world_frame: str
    messages_per_batch: int = 1  # per physics call when running as fast as possible

    @classmethod
    def sim_defaults(cls) -> GraphRates:
        p = load_defaults('whisker_sim', 'sim')
        return cls(
            int(p['samples_per_message']),
            float(p['ground_truth_rate']),
            float(p['arm_pose_rate']),
            str(p['world_frame']),
            int(p['unthrottled_messages_per_batch']),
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

    def __init__(
        self,
        sim: WhiskerSimulator | FilmedSimulator,
        *,
        rates: GraphRates,
        sink: Sink | None,
        angle_limits: tuple[float, float],
    ) -> None:
        self.sim = sim
        self.rates = rates
        self.sink = sink
        self.angle_limits = angle_limits
        self.period_ns = round(sim.sample_period * NS_PER_S)
        self.names = list(sim.whisker_names)
        self.frame = RIG_FRAMES.get(sim.rig, rates.world_frame)
        self.truth_gate = RateGate(rates.ground_truth_rate, sim.sample_period)
        self.arm_gate = RateGate(rates.arm_pose_rate, sim.sample_period)
        self.command = WhiskCommand(len(self.names), initial_angle=0.0)
        self.pattern: WhiskPattern | None = None
        self._cycles_end_ns: int | None = None  # when the last requested cycle ends
        self.last_cycle: int | None = None  # events of later cycles are not passed on
        self.cycles_ended = 0

    @property
    def now_ns(self) -> int:
        return self.sim.sample_index * self.period_ns

    def hold(self, angle: float) -> None:
        """Command a constant whisk angle (no pattern) from now on."""
        self.command = WhiskCommand(len(self.names), initial_angle=float(angle))
        self.pattern = None
        self._cycles_end_ns = None

    def start_whisking(self, params: WhiskParameters, *, cycles: int | None, point_period_ns: int) -> None:
        """Start the open-loop pattern now (cycle 0 starts at once, from the angle held now)."""
        self.pattern = WhiskPattern(params, mode='open_loop', point_period_ns=point_period_ns, start_delay_ns=0)
        self.last_cycle = None if cycles is None else cycles - 1
        self.cycles_ended = 0
        self._cycles_end_ns = None if cycles is None else self.now_ns + int(cycles) * params.period_ns
        self._advance_pattern(self.now_ns)

    def _advance_pattern(self, now_ns: int, *, batch_end_ns: int | None = None) -> None:
        assert self.pattern is not None  # callers advance only a started pattern
        events, trajectories = self.pattern.update(now_ns)
        for traj in trajectories:
            if batch_end_ns is not None and traj.stamp_ns + int(traj.offsets_ns[0]) < batch_end_ns:
                raise RuntimeError(
                    f'a whisk trajectory from {traj.stamp_ns + int(traj.offsets_ns[0])} ns came after the batch '
                    f'that should have played it (to {batch_end_ns} ns): step shorter batches'
                )
            parsed = parse_row_trajectory(traj, self.names, now_ns=now_ns, angle_limits=self.angle_limits)
            # As the sim node does: the robot's whisking motors play each cycle with its jitter.
            self.command.apply(self.sim.vary_whisk(parsed), now_ns)
        for event in events:
            if self.last_cycle is not None and event.cycle.index > self.last_cycle:
                continue
            if event.kind is EventKind.CYCLE_END:
                self.cycles_ended += 1
            if self.sink is not None:
                self.sink('/whisk/cycle', cycle_message(event), now_ns)

    def whisk_cycles(
        self, params: WhiskParameters, *, cycles: int, point_period_ns: int, what: str = 'whisking'
    ) -> int:
        """Whisk ``cycles`` cycles from now, as fast as possible (the sim node's messages per
        physics call when unthrottled), until the last one has ended; returns the samples
        stepped. RuntimeError naming ``what`` if they have not ended 10 s after they should."""
        self.start_whisking(params, cycles=cycles, point_period_ns=point_period_ns)
        t_start, duration = self.sim.time, cycles / params.frequency
        samples = 0
        while self.cycles_ended < cycles:
            if self.sim.time - t_start > duration + 10.0:
                raise RuntimeError(
                    f'{what}: {self.cycles_ended} of {cycles} whisks after {self.sim.time - t_start:.1f} s'
                )
            samples += len(self.advance(messages=self.messages_left(self.rates.messages_per_batch)))
        return samples

    def messages_left(self, limit: int) -> int:
        """Messages for the next batch: ``limit``, or fewer so that the batch ends with the message
        in which the last requested cycle ends (a loop until ``cycles_ended`` then records what
        it would with one message per batch)."""
        if self._cycles_end_ns is None:
            return max(1, int(limit))
        samples = -(-(self._cycles_end_ns - self.now_ns) // self.period_ns)
        return max(1, min(int(limit), -(-samples // self.rates.samples_per_message)))

    def advance(self, n: int | None = None, *, messages: int = 1) -> np.ndarray:
        """Step one batch and pass on its messages; return its Hall volts (n, W, 2).

        The batch is ``messages`` messages' worth of samples (``samples_per_message`` each) unless
        ``n`` is given, stepped in one physics call (as the sim node does when unthrottled) and
        published message by message as :func:`whisker_sim.stepping.message_slots` plans it: the
        state topics carry the state after each message's last sample
        (``WhiskerSimulator.sample_state``), and the pattern generator sees the clock of each
        message's end, as it would in the graph. Its trajectories are planned one cycle ahead,
        so none of them reaches back into the batch just stepped (checked).
        """
        sim = self.sim
        spm = self.rates.samples_per_message
        n = spm * int(messages) if n is None else int(n)
        first = sim.sample_index
        angles = self.command.angles((first + np.arange(n)) * self.period_ns)
        hall = sim.step_samples(n, whisk_angles=angles)
        batch_end_ns = (first + n) * self.period_ns
        for slot in message_slots(first, n, samples_per_message=spm, period_ns=self.period_ns):
            if self.sink is not None:
                self._publish(slot, hall[slot.offset : slot.offset + slot.count], stepped=slot.end - first)
            if self.pattern is not None:
                self._advance_pattern(slot.end_ns, batch_end_ns=batch_end_ns)
        self.command.prune(batch_end_ns)
        return hall

    def _publish(self, slot: MessageSlot, hall: np.ndarray, *, stepped: int) -> None:
        """The messages of one slot of the batch just stepped (``stepped`` samples of it up to the
        slot's end), to the sink; the state topics carry the state after the slot's last sample."""
        sim = self.sim
        sink = self.sink
        assert sink is not None  # advance publishes only to a sink
        sink(
            '/whiskers/deflection',
            messages.deflection_message(
                hall,
                first_sample_index=slot.first,
                stamp_ns=slot.stamp_ns,
                sample_period=sim.sample_period,
                whisker_names=self.names,
                frame_id=self.frame,
            ),
            slot.end_ns,
        )
        arm_due = sim.rig == 'g1' and self.arm_gate.due(slot.first, slot.end)
        truth_due = self.truth_gate.due(slot.first, slot.end)
        if not (arm_due or truth_due):
            return
        state = sim.sample_state(stepped)
        if arm_due:
            head = state.head_position
            sink(
                '/arm/pose',
                messages.pose_message(head.tolist(), stamp_ns=slot.end_ns, frame_id=self.rates.world_frame),
                slot.end_ns,
            )
        if truth_due:
            sink(
                '/sim/ground_truth',
                messages.ground_truth_message(
                    sim.ground_truth(state), self.names, stamp_ns=slot.end_ns, frame_id=self.rates.world_frame
                ),
                slot.end_ns,
            )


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
