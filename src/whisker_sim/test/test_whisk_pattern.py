"""Unit tests of the whisk waveform and cycle plan (expected values in closed form)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from whisker_sim.whisk_pattern import (
    Cycle,
    EventKind,
    WhiskParameters,
    WhiskPattern,
    raised_cosine,
    raised_cosine_rate,
)

MS = 1_000_000
S = 1_000_000_000


def test_raised_cosine_closed_form():
    assert raised_cosine(0.1, 0.7, 0.0) == pytest.approx(0.1)
    assert raised_cosine(0.1, 0.7, 0.5) == pytest.approx(0.4)
    assert raised_cosine(0.1, 0.7, 1.0) == pytest.approx(0.7)
    assert raised_cosine(0.1, 0.7, 0.25) == pytest.approx(0.1 + 0.6 * (1 - math.cos(math.pi / 4)) / 2)
    # Clipped outside [0, 1]: held at the ends.
    assert raised_cosine(0.1, 0.7, -3.0) == pytest.approx(0.1)
    assert raised_cosine(0.1, 0.7, 2.0) == pytest.approx(0.7)
    # Peak rate at mid-segment: (end - start) * pi / (2 * duration); zero at both ends.
    assert raised_cosine_rate(0.1, 0.7, 0.25, 0.5) == pytest.approx(0.6 * math.pi / 0.5)
    assert raised_cosine_rate(0.1, 0.7, 0.25, 0.0) == pytest.approx(0.0)
    assert raised_cosine_rate(0.1, 0.7, 0.25, 1.5) == 0.0


def test_parameters_semantics_and_validation():
    p = WhiskParameters(frequency=2.0, amplitude=0.8, setpoint=0.5)
    assert p.period_ns == 500 * MS
    assert p.retracted_angle == pytest.approx(0.1)
    assert p.protracted_angle == pytest.approx(0.9)
    assert WhiskParameters(frequency=3.0, amplitude=0.5, setpoint=0.0).period_ns == 333_333_333
    for bad, name in (
        ({'frequency': 0.0}, 'frequency'),
        ({'frequency': float('nan')}, 'frequency'),
        ({'amplitude': -0.1}, 'amplitude'),
        ({'protraction_fraction': 1.0}, 'protraction_fraction'),
    ):
        with pytest.raises(ValueError, match=name):
            WhiskParameters(**{'frequency': 2.0, 'amplitude': 0.5, 'setpoint': 0.0, **bad})


def test_cycle_waveform_closed_form():
    p = WhiskParameters(frequency=2.0, amplitude=0.8, setpoint=0.5, protraction_fraction=0.4)
    c = Cycle.plan(3, 10 * S, p)
    assert (c.start_ns, c.planned_retraction_ns, c.end_ns) == (10 * S, 10 * S + 200 * MS, 10 * S + 500 * MS)
    assert c.angle(10 * S) == pytest.approx(0.1)
    assert c.angle(10 * S + 50 * MS) == pytest.approx(0.1 + 0.8 * (1 - math.cos(math.pi / 4)) / 2)
    assert c.angle(10 * S + 100 * MS) == pytest.approx(0.5)
    assert c.angle(10 * S + 200 * MS) == pytest.approx(0.9)
    assert c.angle(10 * S + 350 * MS) == pytest.approx(0.5)  # half-way through the 300 ms retraction
    assert c.angle(10 * S + 500 * MS) == pytest.approx(0.1)
    assert c.angle(11 * S) == pytest.approx(0.1)  # held after the cycle
    # Peak protraction speed 0.8 * pi / (2 * 0.2 s); peak retraction speed -0.8 * pi / (2 * 0.3 s).
    assert c.rate(10 * S + 100 * MS) == pytest.approx(0.8 * math.pi / 0.4)
    assert c.rate(10 * S + 350 * MS) == pytest.approx(-0.8 * math.pi / 0.6)


def test_end_protraction_retracts_from_the_angle_reached_and_keeps_the_cycle_end():
    p = WhiskParameters(frequency=2.0, amplitude=0.8, setpoint=0.5)
    c = Cycle.plan(0, 0, p)
    c.end_protraction(125 * MS)  # half-way through the 250 ms protraction
    assert c.contact_terminated and c.retraction_ns == 125 * MS
    assert c.peak_angle == pytest.approx(0.5)
    assert c.end_ns == 500 * MS
    # Retraction over the remaining 375 ms from 0.5 rad down to 0.1 rad.
    assert c.angle((125 + 187.5) * MS) == pytest.approx(0.3)
    assert c.angle(500 * MS) == pytest.approx(0.1)
    assert c.angle(100 * MS) == pytest.approx(0.1 + 0.8 * (1 - math.cos(math.pi * 0.4)) / 2)
    with pytest.raises(ValueError, match='not protracting'):
        c.end_protraction(300 * MS)


def kinds(events):
    return [(e.kind, e.cycle.index, e.stamp_ns) for e in events]


def test_pattern_plans_one_cycle_ahead_and_reports_events_in_order():
    pattern = WhiskPattern(
        WhiskParameters(frequency=2.0, amplitude=0.8, setpoint=0.5), start_delay_ns=200 * MS, point_period_ns=5 * MS
    )
    events, trajs = pattern.update(1 * S)
    assert events == []
    assert len(trajs) == 1 and trajs[0].stamp_ns == 1200 * MS
    assert trajs[0].offsets_ns[0] == 0 and trajs[0].offsets_ns[-1] == 500 * MS
    assert len(trajs[0].offsets_ns) == 101  # every 5 ms, both ends included
    assert trajs[0].angles[0] == pytest.approx(0.1) and trajs[0].angles[50] == pytest.approx(0.9)

    events, trajs = pattern.update(1200 * MS)
    assert kinds(events) == [(EventKind.CYCLE_START, 0, 1200 * MS)]
    assert [t.stamp_ns for t in trajs] == [1700 * MS]  # cycle 1, sent when cycle 0 starts

    events, trajs = pattern.update(2200 * MS)  # a big clock jump
    assert kinds(events) == [
        (EventKind.PROTRACTION_END, 0, 1450 * MS),
        (EventKind.CYCLE_END, 0, 1700 * MS),
        (EventKind.CYCLE_START, 1, 1700 * MS),
        (EventKind.PROTRACTION_END, 1, 1950 * MS),
        (EventKind.CYCLE_END, 1, 2200 * MS),
        (EventKind.CYCLE_START, 2, 2200 * MS),
    ]
    assert [t.stamp_ns for t in trajs] == [2200 * MS, 2700 * MS]
    assert events[1].cycle.end_ns == 1700 * MS and events[1].cycle.start_ns == 1200 * MS


def test_two_hertz_gives_two_cycles_per_second():
    pattern = WhiskPattern(WhiskParameters(frequency=2.0, amplitude=0.5, setpoint=0.0), start_delay_ns=0)
    ends = []
    for t in range(0, 10 * S + 1, 10 * MS):
        events, _ = pattern.update(t)
        ends += [e for e in events if e.kind is EventKind.CYCLE_END]
    assert len(ends) == 20
    assert [e.stamp_ns for e in ends] == [(k + 1) * 500 * MS for k in range(20)]


def test_parameter_change_applies_from_the_next_unplanned_cycle():
    pattern = WhiskPattern(WhiskParameters(frequency=2.0, amplitude=0.5, setpoint=0.0), start_delay_ns=0)
    pattern.update(0)  # plans cycle 0 and, at its start, cycle 1
    pattern.set_parameters(WhiskParameters(frequency=4.0, amplitude=0.5, setpoint=0.0))
    _, trajs = pattern.update(500 * MS)  # cycle 1 starts: cycle 2 is planned at 4 Hz
    starts = {c.index: (c.start_ns, c.end_ns) for c in pattern.cycles}
    assert starts[1] == (500 * MS, 1000 * MS)
    assert starts[2] == (1000 * MS, 1250 * MS)
    assert trajs[-1].offsets_ns[-1] == 250 * MS


def test_trajectory_interpolates_the_waveform_closely():
    params = WhiskParameters(frequency=2.0, amplitude=1.0, setpoint=0.0)
    pattern = WhiskPattern(params, point_period_ns=5 * MS)
    _, trajs = pattern.update(0)
    cycle = pattern.cycles[0]
    t = np.arange(cycle.start_ns, cycle.end_ns, MS)
    linear = np.interp(t, trajs[0].times_ns, trajs[0].angles)
    # Chord error of a raised cosine: h^2 / 8 * max|theta''| = (5 ms)^2 / 8 * (A / 2) (pi / 0.25 s)^2.
    bound = 0.005**2 / 8 * 0.5 * (math.pi / 0.25) ** 2
    assert np.max(np.abs(linear - cycle.angle(t))) <= bound * 1.01


def test_contact_ends_protraction_and_revises_the_trajectory():
    p = WhiskParameters(frequency=2.0, amplitude=0.8, setpoint=0.5)
    pattern = WhiskPattern(p, mode='contact_modulated', start_delay_ns=0, point_period_ns=5 * MS)
    pattern.update(0)
    pattern.update(100 * MS)
    events, trajs = pattern.contact(onset_ns=90 * MS)
    assert kinds(events) == [(EventKind.PROTRACTION_END, 0, 100 * MS)]
    assert events[0].cycle.contact_terminated and events[0].cycle.retraction_ns == 100 * MS
    peak = 0.1 + 0.8 * (1 - math.cos(math.pi * 0.4)) / 2  # angle at 100 ms of a 250 ms protraction
    assert events[0].cycle.peak_angle == pytest.approx(peak)
    (traj,) = trajs
    assert traj.stamp_ns == 100 * MS and traj.angles[0] == pytest.approx(peak)
    # Retraction to 0.1 rad at the planned cycle end, then the already planned cycle 1 follows.
    i_end = int(np.flatnonzero(traj.times_ns == 500 * MS)[0])
    assert traj.angles[i_end] == pytest.approx(0.1)
    assert traj.times_ns[-1] == 1000 * MS
    assert np.all(np.diff(traj.angles[: i_end + 1]) <= 1e-12)  # monotonic retraction
    # The planned PROTRACTION_END is not reported again; the cycle still ends at 500 ms.
    events, _ = pattern.update(600 * MS)
    assert kinds(events) == [(EventKind.CYCLE_END, 0, 500 * MS), (EventKind.CYCLE_START, 1, 500 * MS)]
    assert events[0].cycle.contact_terminated


def test_contact_reported_ahead_of_the_clock_ends_protraction_at_its_onset():
    p = WhiskParameters(frequency=2.0, amplitude=0.8, setpoint=0.5)
    pattern = WhiskPattern(p, mode='contact_modulated', start_delay_ns=0, point_period_ns=5 * MS)
    pattern.update(0)
    pattern.update(100 * MS)  # the generator's clock lags the contact
    events, trajs = pattern.contact(onset_ns=130 * MS)
    assert kinds(events) == [(EventKind.PROTRACTION_END, 0, 130 * MS)]
    assert events[0].cycle.retraction_ns == 130 * MS
    peak = 0.1 + 0.8 * (1 - math.cos(math.pi * 130 / 250)) / 2  # angle at 130 ms of a 250 ms protraction
    assert events[0].cycle.peak_angle == pytest.approx(peak)
    assert trajs[0].stamp_ns == 130 * MS and trajs[0].angles[0] == pytest.approx(peak)
    # An onset after the planned retraction start changes nothing.
    late = WhiskPattern(p, mode='contact_modulated', start_delay_ns=0)
    late.update(0)
    late.update(200 * MS)
    assert late.contact(onset_ns=260 * MS) == ([], [])


def test_contact_is_ignored_outside_protraction_open_loop_and_when_stale():
    p = WhiskParameters(frequency=2.0, amplitude=0.5, setpoint=0.0)
    open_loop = WhiskPattern(p, start_delay_ns=0)
    open_loop.update(0)
    open_loop.update(100 * MS)
    assert open_loop.contact(onset_ns=100 * MS) == ([], [])

    modulated = WhiskPattern(p, mode='contact_modulated', start_delay_ns=0)
    modulated.update(0)
    modulated.update(300 * MS)  # retracting
    assert modulated.contact(onset_ns=300 * MS) == ([], [])
    modulated.update(520 * MS)  # cycle 1 protracting
    assert modulated.contact(onset_ns=450 * MS) == ([], [])  # onset belongs to cycle 0
    assert len(modulated.contact(onset_ns=510 * MS)[0]) == 1
    assert modulated.contact(onset_ns=515 * MS) == ([], [])  # once per cycle


def test_clock_going_backwards_restarts_the_plan():
    pattern = WhiskPattern(WhiskParameters(frequency=2.0, amplitude=0.5, setpoint=0.0), start_delay_ns=0)
    for t in (0, 500 * MS, 1000 * MS):
        pattern.update(t)
    assert min(c.index for c in pattern.cycles) == 2
    events, trajs = pattern.update(0)
    assert [c.index for c in pattern.cycles] == [0, 1]
    assert kinds(events) == [(EventKind.CYCLE_START, 0, 0)]
    assert [t.stamp_ns for t in trajs] == [0, 500 * MS]


def test_bad_mode_is_rejected():
    with pytest.raises(ValueError, match='mode'):
        WhiskPattern(WhiskParameters(frequency=2.0, amplitude=0.5, setpoint=0.0), mode='random')
