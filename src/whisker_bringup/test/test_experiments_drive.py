"""The direct drive of the simulator core (experiments.drive): the graph's rates, whisking and messages."""

from __future__ import annotations

import math

import numpy as np
import pytest

from whisker_bringup.experiments.drive import GraphRates, GraphStepper, whisk_parameters
from whisker_common.stamps import time_ns
from whisker_sim.simulator import WhiskerSimulator
from whisker_sim.stepping import RateGate, message_slots
from whisker_sim.whisk_pattern import EventKind


def test_rate_gates_and_message_slots() -> None:
    """The plan the sim node and the direct path share (whisker_sim.stepping)."""
    assert RateGate(100.0, 0.001).period == 10 and RateGate(0.0, 0.001).period == 0
    assert RateGate(5000.0, 0.001).period == 1
    gate = RateGate(100.0, 0.001)
    assert gate.due(0, 10) and gate.due(5, 15) and not gate.due(1, 9) and not RateGate(0.0, 0.001).due(0, 100)
    # Over 1 s at 1 kHz in batches of 10: exactly 100 messages at 100 Hz, 20 at 20 Hz.
    for rate, expected in ((100.0, 100), (20.0, 20)):
        assert sum(RateGate(rate, 0.001).due(k, k + 10) for k in range(0, 1000, 10)) == expected
    slots = message_slots(30, 25, samples_per_message=10, period_ns=1_000_000)
    assert [(s.offset, s.first, s.end, s.count) for s in slots] == [(0, 30, 40, 10), (10, 40, 50, 10), (20, 50, 55, 5)]
    assert slots[0].stamp_ns == 31_000_000 and slots[-1].end_ns == 55_000_000


def _sweep(messages: int) -> tuple[list[tuple[str, object, int]], np.ndarray]:
    """A short sweep under the head's motion, whisking 3 cycles, batches of ``messages`` messages."""
    sim = WhiskerSimulator(rig='g1', object_name='hemicylinder_50', seed=5, variability='realistic')
    out: list[tuple[str, object, int]] = []
    stepper = GraphStepper(
        sim, rates=GraphRates.sim_defaults(), sink=lambda t, m, ns: out.append((t, m, ns)), angle_limits=(-0.8, 0.8)
    )
    params = whisk_parameters()
    stepper.hold(params.retracted_angle)
    sim.set_arm_target(sim.head_position + np.array([0.0, 0.02, 0.0]), 0.01)
    stepper.start_whisking(params, cycles=3, point_period_ns=5_000_000)
    hall = []
    while stepper.cycles_ended < 3:
        hall.append(stepper.advance(messages=messages))
    return out, np.concatenate(hall)


def test_batches_of_several_messages_publish_what_single_messages_do() -> None:
    """Five messages per physics call (as the node when unthrottled): the same Hall samples to the
    bit, and the same messages (deflection blocks, ground truth and arm pose at each message's
    end while the head moves, whisk cycle events) with the same stamps and log times."""
    single, hall_1 = _sweep(1)
    batched, hall_5 = _sweep(5)
    assert np.array_equal(hall_1, hall_5)
    assert [(t, ns) for t, _, ns in single] == [(t, ns) for t, _, ns in batched]
    for (topic, a, _), (_, b, _) in zip(single, batched):
        if topic == '/whiskers/deflection':
            assert a.first_sample_index == b.first_sample_index and list(a.hall_x) == list(b.hall_x)
        elif topic == '/arm/pose':
            assert a.pose.position == b.pose.position
        elif topic == '/sim/ground_truth':
            assert a.head_in_object == b.head_in_object and list(a.in_contact) == list(b.in_contact)
        else:
            assert a == b


@pytest.fixture(scope='module')
def recorded() -> dict:
    sim = WhiskerSimulator(rig='g1', object_name='hemicylinder_50', seed=3)
    params = whisk_parameters()
    out: list[tuple[str, object, int]] = []
    stepper = GraphStepper(
        sim,
        rates=GraphRates.sim_defaults(),
        sink=lambda t, m, ns: out.append((t, m, ns)),
        angle_limits=(-0.8, 0.8),
    )
    stepper.hold(params.retracted_angle)
    for _ in range(20):  # 0.2 s holding the retracted angle
        stepper.advance()
    t0 = stepper.now_ns
    stepper.start_whisking(params, cycles=2, point_period_ns=5_000_000)
    track = []
    while stepper.cycles_ended < 2:
        t = stepper.now_ns + np.arange(10) * 1_000_000
        track.append((t, stepper.command.angles(t)[:, 0]))
        stepper.advance()
    return {'sim': sim, 'params': params, 'out': out, 't0': t0, 'track': track, 'stepper': stepper}


def test_whisk_command_follows_the_generator_waveform(recorded: dict) -> None:
    p, t0 = recorded['params'], recorded['t0']
    period = 1.0 / p.frequency
    t = np.concatenate([a for a, _ in recorded['track']])
    angle = np.concatenate([b for _, b in recorded['track']])
    phase = ((t - t0) / 1e9 % period) / period
    lo, hi = p.retracted_angle, p.protracted_angle
    half = phase < p.protraction_fraction
    expected = np.where(
        half,
        lo + (hi - lo) * (1 - np.cos(np.pi * phase / p.protraction_fraction)) / 2,
        hi + (lo - hi) * (1 - np.cos(np.pi * (phase - p.protraction_fraction) / (1 - p.protraction_fraction))) / 2,
    )
    # Linear interpolation between 5 ms way-points of a raised cosine: error <= A pi^2 dt^2 / (8 Tp^2).
    bound = (hi - lo) / 2 * math.pi**2 * 0.005**2 / (8 * (p.protraction_fraction * period) ** 2) + 1e-9
    assert np.max(np.abs(angle - expected)) <= bound
    assert angle.max() == pytest.approx(hi, abs=bound) and angle.min() == pytest.approx(lo, abs=bound)


def test_messages_are_the_graphs(recorded: dict) -> None:
    out, t0 = recorded['out'], recorded['t0']
    topics = [t for t, _, _ in out]
    n_batches = topics.count('/whiskers/deflection')
    assert n_batches == 20 + 100  # 0.2 s hold + 2 whisks of 0.5 s
    assert topics.count('/sim/ground_truth') == n_batches and topics.count('/arm/pose') == n_batches
    cycles = [(m, ns) for t, m, ns in out if t == '/whisk/cycle']
    assert [m.event for m, _ in cycles] == [
        EventKind.CYCLE_START,
        EventKind.PROTRACTION_END,
        EventKind.CYCLE_END,
    ] * 2
    ends = [m for m, _ in cycles if m.event == EventKind.CYCLE_END]
    assert [time_ns(m.cycle_start) - t0 for m in ends] == [0, 500_000_000]
    assert [time_ns(m.cycle_end) - t0 for m in ends] == [500_000_000, 1_000_000_000]
    deflections = [(m, ns) for t, m, ns in out if t == '/whiskers/deflection']
    first, log_ns = deflections[0]
    assert first.num_samples == 10 and first.first_sample_index == 0 and time_ns(first.header.stamp) == 1_000_000
    assert log_ns == 10_000_000  # published when the batch is done
    indices = [m.first_sample_index for m, _ in deflections]
    assert indices == list(range(0, 10 * n_batches, 10))  # no gap, no repeat
    assert list(first.whisker_names) == recorded['sim'].whisker_names
