"""Topic-level tests of the whisk_generator node, driven by a /clock the test publishes."""

from __future__ import annotations

import time

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.duration import Duration
from ros_harness import wait_until
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory

from whisker_common.qos import CLOCK
from whisker_common.stamps import time_msg, time_ns
from whisker_interfaces.msg import ContactEvent, WhiskCycle

MS = 1_000_000
TICK = 10 * MS
ACK_TIMEOUT = Duration(seconds=20)
#: The generator's /clock subscriptions: its own (every tick) and its sim-time clock's.
CLOCK_SUBSCRIPTIONS = 2


def drive_clock(pub, start_ns, end_ns, *, tick_ns=TICK):
    """Publish /clock from start to end (inclusive) every tick; the number of ticks. The
    generator's /clock subscription is reliable and as deep as a recording's: it queues them all."""
    ticks = range(start_ns, end_ns + 1, tick_ns)
    for t in ticks:
        pub.publish(Clock(clock=time_msg(t)))
    return len(ticks)


def endpoints(probe, *inputs):
    """The probe's endpoints, made before the generator starts (so the generator's subscriptions
    know the probe's publishers when they are made): a /clock publisher and subscriptions to the
    generator's outputs; ``inputs`` are further publishers the test needs matched."""
    clock = probe.publisher(Clock, '/clock', CLOCK)
    outputs = [probe.subscribe('whisk/trajectory', JointTrajectory), probe.subscribe('whisk/cycle', WhiskCycle)]
    return clock, [clock, *inputs], outputs


def wait_for_generator(probe, graph, publishers, outputs):
    """Once every publisher is matched with the generator (the first, /clock, with both of its
    subscriptions) and every output with the probe, publish t = 0 until the first trajectory comes back.

    One t = 0 is not always enough: only the probe's side of a match is visible here, and a tick
    sent before the generator's subscription has matched the probe's publisher reaches it only
    with that publisher's next periodic heartbeat, seconds later. t = 0 again changes nothing.
    """
    clock, *inputs = publishers

    def matched():
        assert all(n.alive() for n in graph.nodes), graph.logs()
        return (
            clock.get_subscription_count() >= CLOCK_SUBSCRIPTIONS
            and all(pub.get_subscription_count() >= 1 for pub in inputs)
            and all(sub.get_publisher_count() >= 1 for sub in outputs)
        )

    assert wait_until(matched, timeout=30), f'whisk_generator did not match\n{graph.logs()}'
    deadline = time.monotonic() + 30.0
    while True:
        drive_clock(clock, 0, 0)
        if wait_until(lambda: probe.messages('whisk/trajectory'), timeout=0.05):
            return
        assert all(n.alive() for n in graph.nodes), graph.logs()
        assert time.monotonic() < deadline, f'whisk_generator never published a trajectory\n{graph.logs()}'


def events(probe, kind):
    return [m for m in probe.messages('whisk/cycle') if m.event == kind]


def test_open_loop_2hz_cycles_and_trajectories(graph, probe):
    clock, publishers, outputs = endpoints(probe)
    graph.start('whisker_sim', 'whisk_generator', params={'start_delay': 0.1, 'amplitude': 0.4, 'setpoint': 0.1})
    wait_for_generator(probe, graph, publishers, outputs)
    first = probe.messages('whisk/trajectory')[0]
    assert first.joint_names == ['whisk']
    assert time_ns(first.header.stamp) == 100 * MS  # cycle 0 starts start_delay after t = 0
    assert time_ns(first.points[-1].time_from_start) == 500 * MS
    angles = [p.positions[0] for p in first.points]
    assert angles[0] == pytest.approx(-0.1) and max(angles) == pytest.approx(0.3)  # setpoint -/+ amplitude/2

    drive_clock(clock, 0, 3100 * MS)
    ends = probe.wait_for(
        'whisk/cycle', graph=graph, predicate=lambda m: sum(x.event == WhiskCycle.EVENT_CYCLE_END for x in m) >= 6
    )
    ends = [m for m in ends if m.event == WhiskCycle.EVENT_CYCLE_END]
    assert [m.index for m in ends] == list(range(6))
    assert [time_ns(m.cycle_end) for m in ends] == [100 * MS + (k + 1) * 500 * MS for k in range(6)]
    assert [time_ns(m.header.stamp) for m in ends] == [time_ns(m.cycle_end) for m in ends]
    protraction = events(probe, WhiskCycle.EVENT_PROTRACTION_END)
    retraction = [time_ns(m.retraction_start) for m in protraction[:6]]
    assert retraction == [350 * MS + k * 500 * MS for k in range(6)]
    assert all(m.frequency == pytest.approx(2.0) and not m.contact_terminated for m in ends)
    # One trajectory per cycle, each starting where the previous one ended, sent one cycle ahead.
    stamps = [time_ns(m.header.stamp) for m in probe.messages('whisk/trajectory')]
    assert stamps[:7] == [100 * MS + k * 500 * MS for k in range(7)]


def test_parameters_change_at_run_time(graph, probe):
    clock, publishers, outputs = endpoints(probe)
    graph.start('whisker_sim', 'whisk_generator', params={'start_delay': 0.0})
    wait_for_generator(probe, graph, publishers, outputs)

    def set_param(name, value):
        req = SetParameters.Request(
            parameters=[
                ParameterMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))
            ]
        )
        return probe.call(SetParameters, 'whisk_generator/set_parameters', req).results[0]

    assert set_param('frequency', 4.0).successful
    bad = set_param('frequency', -1.0)
    assert not bad.successful and 'frequency' in bad.reason
    drive_clock(clock, 0, 1600 * MS)
    probe.wait_for(
        'whisk/cycle', graph=graph, predicate=lambda m: sum(x.event == WhiskCycle.EVENT_CYCLE_END for x in m) >= 4
    )
    ends = events(probe, WhiskCycle.EVENT_CYCLE_END)
    # Cycles 0 and 1 were planned at 2 Hz (at the first tick, before the change); cycle 2 is
    # planned when cycle 1 starts, after it.
    durations = [time_ns(m.cycle_end) - time_ns(m.cycle_start) for m in ends[:4]]
    assert durations == [500 * MS, 500 * MS, 250 * MS, 250 * MS]
    assert ends[2].frequency == pytest.approx(4.0)


def test_contact_modulated_protraction_ends_on_contact(graph, probe):
    contact = probe.publisher(ContactEvent, 'mi/contact')
    clock, publishers, outputs = endpoints(probe, contact)
    graph.start(
        'whisker_sim',
        'whisk_generator',
        params={'start_delay': 0.0, 'mode': 'contact_modulated', 'amplitude': 0.8, 'setpoint': 0.0},
    )
    wait_for_generator(probe, graph, publishers, outputs)
    ticks = drive_clock(clock, 0, 100 * MS)
    probe.wait_for('whisk/cycle', graph=graph, count=1)
    # The generator has seen t = 100 ms: every tick is in its queue, then taken.
    assert clock.wait_for_all_acked(ACK_TIMEOUT), 'whisk_generator did not acknowledge /clock'
    probe.wait_until_taken('whisk_generator', ticks)
    contact.publish(
        ContactEvent(kind=ContactEvent.KIND_ONSET, whisker_name='r0w2', whisker_index=2, onset=time_msg(95 * MS))
    )
    msgs = probe.wait_for(
        'whisk/cycle', graph=graph, predicate=lambda m: any(x.event == WhiskCycle.EVENT_PROTRACTION_END for x in m)
    )
    (end,) = [m for m in msgs if m.event == WhiskCycle.EVENT_PROTRACTION_END]
    assert end.contact_terminated and end.index == 0
    assert time_ns(end.retraction_start) == 100 * MS
    revised = probe.wait_for('whisk/trajectory', count=3, graph=graph)[-1]
    assert time_ns(revised.header.stamp) == 100 * MS
    angles = np.array([p.positions[0] for p in revised.points])
    offsets = np.array([time_ns(p.time_from_start) for p in revised.points])
    peak = -0.4 + 0.8 * (1 - np.cos(np.pi * 0.4)) / 2  # reached at 100 ms of a 250 ms protraction
    assert angles[0] == pytest.approx(peak)
    assert angles[offsets == 400 * MS][0] == pytest.approx(-0.4)  # retracted at the planned end (500 ms)
    assert angles.max() == pytest.approx(0.4)  # cycle 1 (included) is a full whisk
    assert np.all(np.diff(angles[offsets <= 400 * MS]) <= 1e-12)
    # The cycle still ends at 500 ms, flagged as contact-terminated; no second PROTRACTION_END.
    drive_clock(clock, 110 * MS, 600 * MS)
    msgs = probe.wait_for(
        'whisk/cycle', graph=graph, predicate=lambda m: any(x.event == WhiskCycle.EVENT_CYCLE_END for x in m)
    )
    (cycle_end,) = [m for m in msgs if m.event == WhiskCycle.EVENT_CYCLE_END]
    assert time_ns(cycle_end.cycle_end) == 500 * MS and cycle_end.contact_terminated
    assert len([m for m in msgs if m.event == WhiskCycle.EVENT_PROTRACTION_END and m.index == 0]) == 1
