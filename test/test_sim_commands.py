"""Topic-level tests of the sim node's commands: arm, whisk trajectory, bad input."""

from __future__ import annotations

import time

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, PoseStamped
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from whisker_common.stamps import time_ns
from whisker_interfaces.msg import ArmCommand, GroundTruth, StageSetpoint, WhiskerDeflection
from whisker_sim.messages import deflection_arrays

MS = 1_000_000
HOME = (-0.145, 0.0, 0.130)


def sample_count(probe):
    msgs = probe.messages('whiskers/deflection')
    return msgs[-1].first_sample_index + msgs[-1].num_samples if msgs else 0


def wait_samples(probe, graph, end_index, timeout=120):
    probe.wait_for(
        'whiskers/deflection',
        timeout=timeout,
        graph=graph,
        predicate=lambda m: bool(m) and (m[-1].first_sample_index + m[-1].num_samples >= end_index),
    )


def hall_between(probe, start_index, end_index):
    """Hall volts (n, W, 2) of the samples with index in [start_index, end_index)."""
    out = []
    for m in probe.messages('whiskers/deflection'):
        idx = m.first_sample_index + np.arange(m.num_samples)
        keep = (idx >= start_index) & (idx < end_index)
        if keep.any():
            out.append(deflection_arrays(m)[keep])
    return np.concatenate(out)


def _held_at(poses, x_target, hold_s):
    """True once the last ``hold_s`` seconds of poses (by stamp) all lie at ``x_target`` or beyond."""
    if not poses:
        return False
    t_end = time_ns(poses[-1].header.stamp) * 1e-9
    there = [p.pose.position.x >= x_target - 1e-6 for p in poses if time_ns(p.header.stamp) * 1e-9 >= t_end - hold_s]
    first = time_ns(poses[0].header.stamp) * 1e-9
    return t_end - first > hold_s and all(there)


def trajectory(joints, points_ms, positions):
    return JointTrajectory(
        joint_names=joints,
        points=[
            JointTrajectoryPoint(positions=list(p), time_from_start=Duration(sec=t // 1000, nanosec=(t % 1000) * MS))
            for t, p in zip(points_ms, positions)
        ],
    )


@pytest.mark.parametrize('real_time_factor', [1.0, 0.0], ids=['real_time', 'fastest'])
def test_head_follows_arm_command_at_the_commanded_speed(graph, probe, real_time_factor):
    """Also unthrottled, where one physics call steps 5 messages' worth: each pose carries the
    head position of its own stamp, not that of the end of its batch."""
    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    probe.subscribe('arm/pose', PoseStamped)
    graph.start('whisker_sim', 'sim', params={'real_time_factor': real_time_factor})
    wait_samples(probe, graph, 200)
    # COMMAND is volatile: a command published before discovery has matched the new publisher to
    # the sim's subscription would be dropped, so publish once it has matched.
    cmd = probe.publisher(ArmCommand, 'arm/command', matched=True)
    target = (HOME[0] + 0.020, HOME[1], HOME[2])
    cmd.publish(ArmCommand(target=Point(x=target[0], y=target[1], z=target[2]), max_speed=0.02))
    # Wait on the poses until the head has held the target for 0.2 s of sim time; a head that
    # stops short times out with the poses that arrived.
    probe.wait_for('arm/pose', timeout=60, graph=graph, predicate=lambda m: _held_at(m, target[0], 0.2))
    poses = probe.messages('arm/pose')
    t = np.array([time_ns(p.header.stamp) for p in poses]) * 1e-9
    x = np.array([p.pose.position.x for p in poses])
    moving = np.flatnonzero(x > HOME[0] + 1e-6)
    assert moving.size, 'the head never moved'
    t0 = t[moving[0]]
    # Cruise between 0.2 s and 0.8 s after the start: 20 mm/s (acceleration phase lasts 20 ms).
    cruise = (t > t0 + 0.2) & (t < t0 + 0.8)
    speed = np.polyfit(t[cruise], x[cruise], 1)[0]
    assert speed == pytest.approx(0.020, rel=0.02)
    # Poses every 10 ms of sim time, and in the cruise every step is 20 mm/s * 10 ms = 0.2 mm.
    assert np.all(np.diff(np.round(t * 1000)) == 10)
    assert np.diff(x[cruise]) == pytest.approx(np.full(np.count_nonzero(cruise) - 1, 0.0002), abs=1e-7)
    assert x[-1] == pytest.approx(target[0], abs=1e-6)
    assert t[np.argmax(x >= target[0] - 1e-6)] - t0 == pytest.approx(1.02, abs=0.03)
    assert np.allclose([p.pose.position.y for p in poses], 0.0) and np.allclose(
        [p.pose.position.z for p in poses], HOME[2]
    )


def test_touching_whisker_deflects_far_above_noise_free_one_stays_within_it(graph, probe):
    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    probe.subscribe('sim/ground_truth', GroundTruth)
    graph.start('whisker_sim', 'sim', params={'real_time_factor': 0.0})
    wait_samples(probe, graph, 500)
    start = sample_count(probe)
    # Protract all whiskers to 0.2 rad over 0.3 s and hold: the two long ones reach the object.
    # The sim runs as fast as it can: a trajectory published before discovery has matched the new
    # publisher reaches it late (or, volatile, not at all), after the window below has gone by.
    pub = probe.publisher(JointTrajectory, 'whisk/trajectory', matched=True)
    start = sample_count(probe)
    pub.publish(trajectory(['whisk'], [300], [[0.2]]))
    wait_samples(probe, graph, start + 2000)
    # Ground truth travels on its own topic: on a loaded machine it can arrive after the deflection.
    probe.wait_for(
        'sim/ground_truth',
        timeout=60,
        graph=graph,
        predicate=lambda m: bool(m) and (time_ns(m[-1].header.stamp) >= (start + 2000) * MS),
    )
    baseline = hall_between(probe, 100, start)
    held = hall_between(probe, start + 1500, start + 2000)
    noise = baseline.std(axis=0)  # (W, 2)
    assert np.all(noise < 0.002), f'noise floor {noise}'
    shift = np.abs(held.mean(axis=0) - baseline.mean(axis=0))[:, 0]  # in-plane (x) axis
    truth = [m for m in probe.messages('sim/ground_truth') if time_ns(m.header.stamp) > (start + 1500) * MS]
    contact = np.array([m.in_contact for m in truth]).mean(axis=0)  # share of the window in contact
    touching, free = contact > 0.8, contact == 0.0
    assert touching.any() and free.any(), f'touching {touching}, free {free}'
    assert np.all(shift[touching] > 50 * noise[touching, 0]), f'shift {shift}, noise {noise[:, 0]}'
    assert np.all(shift[free] < 3 * noise[free, 0] + 0.001), f'shift {shift}, noise {noise[:, 0]}'
    assert np.all(held.std(axis=0)[free, 0] < 2 * noise[free, 0] + 0.0005)


def test_bad_commands_are_rejected_with_a_reason_and_samples_keep_flowing(graph, probe):
    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    sim = graph.start('whisker_sim', 'sim', params={'real_time_factor': 0.0})
    wait_samples(probe, graph, 200)
    # Each publisher publishes once discovery has matched it (COMMAND is volatile: earlier
    # messages would be dropped and their rejections never logged).
    arm = probe.publisher(ArmCommand, 'arm/command', matched=True)
    arm.publish(ArmCommand(target=Point(x=float('nan'), y=0.0, z=0.1), max_speed=0.1))
    arm.publish(ArmCommand(target=Point(x=0.0, y=0.0, z=2.0), max_speed=0.1))
    arm.publish(ArmCommand(target=Point(x=0.0, y=0.0, z=0.2), max_speed=-1.0))
    probe.publisher(StageSetpoint, 'xy_stage/command', matched=True).publish(StageSetpoint(x=0.0, y=0.1))
    whisk = probe.publisher(JointTrajectory, 'whisk/trajectory', matched=True)
    whisk.publish(trajectory(['r0w9_whisk'], [100], [[0.1]]))
    whisk.publish(trajectory(['whisk'], [100], [[float('nan')]]))
    whisk.publish(trajectory(['whisk'], [100], [[3.0]]))
    whisk.publish(trajectory(['whisk'], [100, 50], [[0.1], [0.2]]))
    expected = [
        'rejected arm/command: arm target must be 3 finite numbers',
        'rejected arm/command: arm target [0.0, 0.0, 2.0] outside the workspace',
        'rejected arm/command: arm max_speed must be a positive number',
        "rejected xy_stage/command: rig is 'g1': there is no XY stage",
        "rejected whisk/trajectory: unknown joint(s) ['r0w9_whisk']",
        'rejected whisk/trajectory: point 0 has a non-finite position',
        'rejected whisk/trajectory: point 0 position 3 rad',
        'rejected whisk/trajectory: time_from_start must increase strictly',
    ]
    deadline = time.monotonic() + 30
    while not all(e in sim.output() for e in expected) and time.monotonic() < deadline:
        time.sleep(0.1)
    log = sim.output()
    for line in expected:
        assert line in log, f'missing log line {line!r}'
    assert all('[WARN]' in x for x in log.splitlines() if 'rejected' in x)
    assert sim.alive()
    before = sample_count(probe)
    wait_samples(probe, graph, before + 500, timeout=60)
    msgs = probe.messages('whiskers/deflection')
    assert np.all(np.diff([m.first_sample_index for m in msgs]) == 10)


@pytest.mark.parametrize(('name', 'value'), [('unthrottled_messages_per_batch', 0), ('samples_per_message', 0)])
def test_bad_batch_parameter_stops_the_node_with_a_reason(graph, name, value):
    sim = graph.start('whisker_sim', 'sim', params={name: value})
    assert sim.process.wait(timeout=60) == 2
    assert f"parameter '{name}' = {value} is not allowed: must be an integer in [1, 1000]" in sim.output()
