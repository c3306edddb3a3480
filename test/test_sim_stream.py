"""Topic-level tests of the sim node's sample stream: rate in simulated time, no loss, stamps."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from whisker_common.qos import CLOCK, LATCHED
from whisker_common.stamps import time_ns
from whisker_interfaces.msg import GroundTruth, WhiskerDeflection
from whisker_sim.messages import deflection_arrays

MS = 1_000_000
SIM_SECONDS = 3


def samples_up_to(seconds):
    def enough(msgs):
        return bool(msgs) and msgs[-1].first_sample_index + msgs[-1].num_samples >= seconds * 1000

    return enough


def samples_spanning(seconds):
    """Enough once the messages received cover ``seconds`` of simulated time from the first one.

    Counted from the first message the probe got, not from time 0: on a loaded machine discovery
    can match the probe seconds after the sim started publishing.
    """

    def enough(msgs):
        return (
            bool(msgs)
            and (msgs[-1].first_sample_index + msgs[-1].num_samples - msgs[0].first_sample_index) >= seconds * 1000
        )

    return enough


@pytest.mark.parametrize('real_time_factor', [1.0, 0.0], ids=['real_time', 'fastest'])
def test_1khz_in_sim_time_without_loss(graph, probe, real_time_factor):
    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    probe.subscribe('/clock', Clock, CLOCK)
    graph.start('whisker_sim', 'sim', params={'real_time_factor': real_time_factor, 'samples_per_message': 10})
    msgs = probe.wait_for('whiskers/deflection', predicate=samples_spanning(SIM_SECONDS), timeout=120, graph=graph)
    # The probe may join after the first messages; from its first message on, nothing is lost.
    first = [m.first_sample_index for m in msgs]
    counts = [m.num_samples for m in msgs]
    assert all(c == 10 for c in counts)
    assert np.all(np.diff(first) == 10), 'gap or duplicate in first_sample_index'
    # Stamps: sample k is the state at (k + 1) ms; the message carries its first sample's time.
    assert all(time_ns(m.header.stamp) == (m.first_sample_index + 1) * MS for m in msgs)
    assert all(m.sample_period == pytest.approx(0.001) for m in msgs)
    # 1000 samples in each whole simulated second the probe saw completely.
    stamps = np.concatenate([(m.first_sample_index + 1 + np.arange(m.num_samples)) * MS for m in msgs])
    whole_seconds = range(int(np.ceil(stamps[0] / 1e9)), int(stamps[-1] // 1e9))
    assert len(whole_seconds) >= SIM_SECONDS - 1
    for second in whole_seconds:
        in_second = np.count_nonzero((stamps > second * 1e9) & (stamps <= (second + 1) * 1e9))
        assert abs(in_second - 1000) <= 1, f'{in_second} samples in simulated second {second}'
    # Hall values: 4 whiskers, both axes, around the 2.5 V offset.
    hall = np.concatenate([deflection_arrays(m) for m in msgs])
    assert hall.shape[1:] == (4, 2) and np.all(np.abs(hall - 2.5) < 0.1)
    # /clock follows every message with the time of its last sample; it never goes backwards.
    clock = [time_ns(c.clock) for c in probe.messages('/clock')]
    assert np.all(np.diff(clock) == 10 * MS)
    # Where both streams overlap, the ticks are exactly the messages' ends. The two topics are
    # delivered independently, so either one may start later or run ahead of the other.
    ends = {(m.first_sample_index + m.num_samples) * MS for m in msgs}
    lo, hi = max(min(ends), min(clock)), min(max(ends), max(clock))
    ticks_in_overlap = {c for c in clock if lo <= c <= hi}
    assert len(ticks_in_overlap) >= 100, f'{len(ticks_in_overlap)} /clock ticks over {len(msgs)} messages'
    assert ticks_in_overlap == {e for e in ends if lo <= e <= hi}


def test_ancillary_topics(graph, probe):
    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    probe.subscribe('whiskers/joint_states', JointState)
    probe.subscribe('arm/pose', PoseStamped)
    probe.subscribe('sim/ground_truth', GroundTruth)
    probe.subscribe('whiskers/markers', MarkerArray, LATCHED)
    graph.start('whisker_sim', 'sim', params={'real_time_factor': 0.0, 'rows': 2})
    probe.wait_for('whiskers/deflection', predicate=samples_up_to(2), timeout=120, graph=graph)
    # The sim publishes an ancillary topic only once it sees a subscriber, so each one starts
    # whenever discovery matched it (at an unthrottled sim that can be after 2 s of sim time).
    for topic in ('whiskers/joint_states', 'arm/pose', 'sim/ground_truth'):
        probe.wait_for(topic, count=5, timeout=60, graph=graph)
    joints = probe.messages('whiskers/joint_states')
    # 100 Hz of simulated time, stamped on the 10 ms grid.
    assert np.all(np.diff([time_ns(m.header.stamp) for m in joints]) == 10 * MS)
    assert len(joints[-1].name) == len(joints[-1].position) == len(joints[-1].velocity) > 8
    pose = probe.messages('arm/pose')[-1]
    assert pose.header.frame_id == 'world'
    assert (pose.pose.position.x, pose.pose.position.z) == pytest.approx((-0.145, 0.130))
    truth = probe.messages('sim/ground_truth')[-1]
    assert truth.rig == 'g1' and truth.object_name == 'hemicylinder_50'
    assert truth.object_diameter == pytest.approx(0.05)
    assert truth.whisker_names == [f'r{r}w{k}' for r in range(2) for k in range(4)]
    assert len(truth.in_contact) == 8
    assert truth.head_in_object.x == pytest.approx(-0.145)
    markers = probe.wait_for('whiskers/markers', graph=graph)[-1].markers
    strips = [m for m in markers if m.type == Marker.LINE_STRIP]
    assert len(strips) == 8 and all(len(m.points) == 11 for m in strips)  # N = 10 segments
    assert {m.ns for m in markers} >= {'whiskers', 'contacts', 'head', 'object_surface', 'object_base'}
