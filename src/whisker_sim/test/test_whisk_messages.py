"""Unit tests of the core-state -> ROS message conversions of the sim node."""

from __future__ import annotations

import numpy as np
import pytest
from visualization_msgs.msg import Marker

from whisker_common import stamps
from whisker_sim import messages


def test_time_round_trip():
    t = stamps.time_msg(12_345_678_901)
    assert (t.sec, t.nanosec) == (12, 345_678_901)
    assert stamps.time_ns(t) == 12_345_678_901


def test_deflection_message_is_sample_major_and_round_trips():
    hall = np.arange(3 * 4 * 2, dtype=float).reshape(3, 4, 2) * 0.001 + 2.5
    msg = messages.deflection_message(
        hall,
        first_sample_index=40,
        stamp_ns=41_000_000,
        sample_period=0.001,
        whisker_names=['a', 'b', 'c', 'd'],
        frame_id='head',
    )
    assert msg.num_samples == 3 and msg.first_sample_index == 40
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (0, 41_000_000)
    # Sample s of whisker w at flat index s * W + w: sample 2, whisker 1, x axis = hall[2, 1, 0].
    assert msg.hall_x[2 * 4 + 1] == pytest.approx(hall[2, 1, 0], abs=1e-6)
    assert msg.hall_y[2 * 4 + 1] == pytest.approx(hall[2, 1, 1], abs=1e-6)
    np.testing.assert_allclose(messages.deflection_arrays(msg), hall, atol=1e-6)


def test_joint_state_and_pose():
    js = messages.joint_state_message(['j0', 'j1'], np.array([0.5, -0.25]), np.array([1.0, 2.0]), stamp_ns=5)
    assert list(js.position) == [0.5, -0.25] and list(js.velocity) == [1.0, 2.0]
    pose = messages.pose_message((0.1, 0.2), stamp_ns=0, frame_id='table')
    assert (pose.pose.position.x, pose.pose.position.y, pose.pose.position.z) == (0.1, 0.2, 0.0)
    assert pose.pose.orientation.w == 1.0 and pose.header.frame_id == 'table'


@pytest.mark.parametrize(
    'names',
    [
        ['j0'],
        ['a', 'bb', 'ccc', 'dddd', 'eeeee'],
        [f'r{r}w{k}_s{j}_x' for r in range(6) for k in range(4) for j in range(10)],
    ],
)
def test_joint_state_cdr_is_the_serialized_message(names):
    """The sim node's joint states as CDR bytes: they deserialize to the message of the same
    names, stamp and values, as its own serialization does."""
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    rng = np.random.default_rng(len(names))
    cdr = messages.JointStateCdr(names)
    for stamp_ns in (0, 41_000_000, 123 * 10**9 + 7):
        pos, vel = rng.normal(size=len(names)), rng.normal(size=len(names))
        data = cdr(pos, vel, stamp_ns=stamp_ns)
        reference = serialize_message(messages.joint_state_message(names, pos, vel, stamp_ns=stamp_ns))
        msg = deserialize_message(data, JointState)
        assert list(msg.name) == names and list(msg.effort) == [] and msg.header.frame_id == ''
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(stamp_ns, 10**9)
        assert list(msg.position) == pos.tolist() and list(msg.velocity) == vel.tolist()
        assert deserialize_message(reference, JointState) == msg
        assert len(data) == len(reference) - 4  # rclpy's serializer adds 4 bytes of trailing padding


def test_ground_truth_message():
    truth = {
        'rig': 'g1',
        'object_name': 'hemicylinder_50',
        'object_index': 2,
        'object_diameter': 0.05,
        'head_in_object': np.array([0.01, 0.0, 0.13]),
        'pole_position': np.zeros(3),
        'pole_radial_distance': float('nan'),
        'in_contact': np.array([True, False]),
    }
    msg = messages.ground_truth_message(truth, ['r0w0', 'r0w1'], stamp_ns=1, frame_id='world')
    assert msg.object_index == 2 and msg.head_in_object.z == pytest.approx(0.13)
    assert msg.in_contact == [True, False] and msg.whisker_names == ['r0w0', 'r0w1']


def test_marker_array():
    lines = [np.array([[0, 0, 0], [0.01, 0, 0], [0.02, 0.001, 0]]), np.array([[0, 0.03, 0], [0.01, 0.03, 0]])]
    scene = [
        {
            'name': 'object_surface',
            'shape': 'cylinder',
            'position': (0, 0, 0.05),
            'orientation': (0.8, 0.6, 0.0, 0.0),
            'size': (0.05, 0.05, 0.15),
        },
        {'name': 'head', 'shape': 'box', 'position': (0, 0, 0.2), 'size': (0.1, 0.1, 0.1)},
    ]
    out = messages.marker_array(
        lines, [False, True], np.array([[0.02, 0.001, 0.0]]), scene, stamp_ns=0, frame_id='world'
    )
    assert out.markers[0].action == Marker.DELETEALL
    kinds = [(m.ns, m.type) for m in out.markers[1:]]
    assert kinds == [
        ('whiskers', Marker.LINE_STRIP),
        ('whiskers', Marker.LINE_STRIP),
        ('contacts', Marker.SPHERE_LIST),
        ('object_surface', Marker.CYLINDER),
        ('head', Marker.CUBE),
    ]
    assert len(out.markers[1].points) == 3 and out.markers[1].points[2].y == pytest.approx(0.001)
    assert out.markers[2].color == messages.TOUCHING_COLOUR
    assert out.markers[4].scale.z == pytest.approx(0.15)
    q = out.markers[4].pose.orientation  # (w, x, y, z) in, ROS (x, y, z, w) out
    assert (q.x, q.y, q.z, q.w) == pytest.approx((0.6, 0.0, 0.0, 0.8))
    assert out.markers[5].pose.orientation.w == 1.0
    assert out.markers[5].color == messages.ROBOT_COLOUR and out.markers[4].color == messages.OBJECT_COLOUR
    with pytest.raises(ValueError, match='unknown shape'):
        torus = {'shape': 'torus', 'position': (0, 0, 0), 'size': (1, 1, 1)}
        messages.marker_array([], [], np.zeros((0, 3)), [torus], stamp_ns=0, frame_id='world')


def test_session_variability_message_carries_the_draws_as_json():
    from whisker_sim.simulator import WhiskerSimulator

    sim = WhiskerSimulator(rig='stage', variability='realistic', robot_seed=3, session_seed=11)
    description = sim.describe_variability()
    msg = messages.session_variability_message(description, stamp_ns=2_500_000)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (0, 2_500_000)
    assert (msg.profile, msg.robot_seed, msg.session_seed, msg.rig) == ('realistic', 3, 11, 'stage')
    assert messages.session_variability_draws(msg) == description
    # The same session gives the same text (sorted keys), another session other draws.
    assert messages.session_variability_message(description, stamp_ns=0).draws_json == msg.draws_json
    sim.new_session(12)
    other = messages.session_variability_message(sim.describe_variability(), stamp_ns=0)
    assert messages.session_variability_draws(other)['session'] != description['session']


def test_session_variability_message_refuses_seeds_beyond_uint32():
    description = {'profile': 'ideal', 'rig': 'g1', 'robot_seed': 2**32, 'session_seed': 0}
    with pytest.raises(ValueError, match=r'robot_seed must be an integer in 0\.\.4294967295, got 4294967296'):
        messages.session_variability_message(description, stamp_ns=0)
