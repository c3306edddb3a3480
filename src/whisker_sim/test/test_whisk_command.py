"""Unit tests of the simulator's whisk trajectory tracks (hand-computed values)."""

from __future__ import annotations

import numpy as np
import pytest

from whisker_sim.whisk_command import WhiskCommand, parse_trajectory, whisk_joint_names

MS = 1_000_000
NAMES = ['r0w0', 'r0w1', 'r0w2']
LIMITS = (-1.0, 1.0)


def parse(joints, offsets_ms, positions, *, stamp_ns=1000 * MS, now_ns=1000 * MS):
    return parse_trajectory(
        joints, NAMES, stamp_ns, [o * MS for o in offsets_ms], positions, now_ns=now_ns, angle_limits=LIMITS
    )


def test_parse_whole_row_and_per_whisker():
    traj = parse(['whisk'], [0, 100], [[0.1], [0.2]])
    assert traj.whisker_indices == (0, 1, 2)
    assert list(traj.times_ns) == [1000 * MS, 1100 * MS]
    traj = parse(['r0w2_whisk', 'r0w0_whisk'], [10], [[0.3, -0.3]])
    assert traj.whisker_indices == (2, 0)
    assert traj.angles.tolist() == [[0.3, -0.3]]
    assert whisk_joint_names(NAMES) == ['r0w0_whisk', 'r0w1_whisk', 'r0w2_whisk']


def test_zero_stamp_means_now():
    traj = parse(['whisk'], [50], [[0.0]], stamp_ns=0, now_ns=7 * MS)
    assert list(traj.times_ns) == [57 * MS]


@pytest.mark.parametrize(
    'joints, offsets, positions, reason',
    [
        (['whisk', 'r0w0_whisk'], [0], [[0.0, 0.0]], 'cannot be combined'),
        (['r0w9_whisk'], [0], [[0.0]], 'unknown joint.*r0w9_whisk'),
        (['arm_x'], [0], [[0.0]], 'unknown joint'),
        (['whisk', 'whisk'], [0], [[0.0, 0.0]], 'duplicate'),
        ([], [0], [[]], 'no joint'),
        (['whisk'], [], [], 'no trajectory points'),
        (['whisk'], [0, 0], [[0.0], [0.1]], 'increase strictly: point 1'),
        (['whisk'], [0], [[0.0, 0.1]], 'point 0 has 2 positions for 1 joints'),
        (['whisk'], [0, 10], [[0.0], [float('nan')]], 'point 1 has a non-finite'),
        (['whisk'], [0], [[1.5]], r'outside the whisk range \[-1, 1\]'),
    ],
)
def test_parse_rejects_with_reason(joints, offsets, positions, reason):
    with pytest.raises(ValueError, match=reason):
        parse(joints, offsets, positions)


def test_initial_hold_and_ramp_to_a_future_point():
    cmd = WhiskCommand(3, initial_angle=0.2)
    assert cmd.angles(np.array([0, 5 * MS])).tolist() == [[0.2] * 3, [0.2] * 3]
    assert cmd.apply(parse(['whisk'], [100, 200], [[0.6], [0.4]], stamp_ns=1100 * MS), 1000 * MS)
    # Linear from (1.0 s, 0.2) to (1.2 s, 0.6), then to (1.3 s, 0.4), then held.
    got = cmd.angles(np.array([1000, 1100, 1200, 1250, 1300, 5000]) * MS)
    np.testing.assert_allclose(got[:, 0], [0.2, 0.4, 0.6, 0.5, 0.4, 0.4])
    np.testing.assert_allclose(got[:, 2], got[:, 0])


def test_new_trajectory_replaces_the_plan_from_its_first_point_only():
    cmd = WhiskCommand(3)
    cmd.apply(parse(['whisk'], [0, 1000], [[0.0], [1.0]], stamp_ns=0, now_ns=0), 0)
    # At t = 0.2 s a trajectory starting at 0.6 s arrives: 0..0.6 s keeps the old ramp.
    cmd.apply(parse(['whisk'], [0, 100], [[-0.5], [-0.5]], stamp_ns=600 * MS, now_ns=200 * MS), 200 * MS)
    got = cmd.angles(np.array([200, 400, 500, 600, 700, 900]) * MS)[:, 1]
    # Old ramp at 0.5 s is 0.5; from the last kept old point (0.2 s, 0.2) straight to (0.6 s, -0.5).
    np.testing.assert_allclose(got, [0.2, 0.2 + (-0.7) * 0.5, 0.2 + (-0.7) * 0.75, -0.5, -0.5, -0.5])


def test_late_trajectory_continues_from_the_current_angle():
    cmd = WhiskCommand(3, initial_angle=0.0)
    # Way-points at 0.9 s and 1.1 s arrive at 1.0 s: the past one is skipped, no jump.
    assert cmd.apply(parse(['whisk'], [0, 200], [[0.8], [0.4]], stamp_ns=900 * MS), 1000 * MS)
    np.testing.assert_allclose(cmd.angles(np.array([1000, 1050, 1100]) * MS)[:, 0], [0.0, 0.2, 0.4])


def test_trajectory_wholly_in_the_past_holds_its_last_point():
    cmd = WhiskCommand(3, initial_angle=0.0)
    assert not cmd.apply(parse(['whisk'], [0, 100], [[0.8], [0.3]], stamp_ns=100 * MS), 1000 * MS)
    np.testing.assert_allclose(cmd.angles(np.array([1000, 2000]) * MS)[:, 0], [0.3, 0.3])


def test_per_whisker_trajectories_are_independent():
    cmd = WhiskCommand(3, initial_angle=0.1)
    cmd.apply(parse(['r0w1_whisk'], [100], [[0.5]], stamp_ns=0, now_ns=0), 0)
    got = cmd.angles(np.array([0, 50, 100]) * MS)
    np.testing.assert_allclose(got[:, 1], [0.1, 0.3, 0.5])
    np.testing.assert_allclose(got[:, 0], [0.1, 0.1, 0.1])
    np.testing.assert_allclose(got[:, 2], [0.1, 0.1, 0.1])


def test_prune_keeps_the_command():
    cmd = WhiskCommand(3)
    cmd.apply(parse(['whisk'], list(range(0, 1000, 10)), [[0.001 * i] for i in range(100)], stamp_ns=0, now_ns=0), 0)
    t = np.arange(505, 1200, 7) * MS
    before = cmd.angles(t)
    cmd.prune(505 * MS)
    np.testing.assert_allclose(cmd.angles(t), before)
    assert len(cmd._times[0]) == 50
