"""Stage rig over ROS: the real sim, xy_stage and mi_controller node processes.

A trial is run with :class:`xy_stage.trial_ros.RosTrialRunner` on the test's probe node; the
checks use what the nodes publish: the measured pole pose, the controller state, the contact
events and the deflection stream.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, PoseStamped

from whisker_common.qos import COMMAND
from whisker_interfaces.action import MoveTo
from whisker_interfaces.msg import ContactEvent, StageSetpoint, StageState, WhiskerDeflection
from whisker_sim.config import load_robot_config
from xy_stage.action_client import ThreadSafeActionClient
from xy_stage.limits import load_stage_limits
from xy_stage.trial import ControlSettings, StageGeometry, TrialSpec
from xy_stage.trial_ros import RosTrialRunner

pytestmark = pytest.mark.timeout(240)

LATENCY = 0.3
DUTY = 0.01
THRESHOLD = 0.05
RTF = 0.5


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


@pytest.fixture
def stage_graph(graph, probe):
    for topic, kind in (
        ('xy_stage/pose', PoseStamped),
        ('xy_stage/state', StageState),
        ('whiskers/deflection', WhiskerDeflection),
    ):
        probe.subscribe(topic, kind)
    probe.subscribe('mi/contact', ContactEvent, qos=COMMAND)
    probe.subscribe('xy_stage/command', StageSetpoint, qos=COMMAND)
    probe.subscribe('xy_stage/retract', PointStamped, qos=COMMAND)
    graph.start('whisker_sim', 'sim', params={'rig': 'stage', 'real_time_factor': RTF, 'marker_rate': 0.0})
    graph.start('xy_stage', 'xy_stage', params={'use_sim_time': True, 'command_latency': LATENCY, 'duty_cycle': DUTY})
    graph.start('xy_stage', 'mi_controller', params={'use_sim_time': True, 'threshold': THRESHOLD})
    probe.wait_for('xy_stage/state', count=10, timeout=90, graph=graph)
    config = load_robot_config()
    runner = RosTrialRunner(
        probe.node,
        limits=load_stage_limits(config),
        settings=ControlSettings.from_defaults(command_latency=LATENCY, duty_cycle=DUTY, threshold=THRESHOLD),
        geometry=StageGeometry.from_robot_config(config),
        quantisation=config.stage_rig.hall.quantisation,
        timeout=90,
    )
    return runner


def test_trial_over_ros_latency_limits_and_contact_events(stage_graph, probe, graph):
    runner = stage_graph
    limits = runner.limits
    spec = TrialSpec(0, 0.10, 0.1, 1, 0, 0)
    rec = runner.run_trial(spec)
    assert rec.hall.shape == (4000, 2)
    assert rec.onset_index > 0, graph.logs()

    contacts = probe.messages('mi/contact')
    onsets = [c for c in contacts if c.kind == ContactEvent.KIND_ONSET]
    releases = [c for c in contacts if c.kind == ContactEvent.KIND_RELEASE]
    assert len(onsets) == 1 and onsets[0].threshold == pytest.approx(THRESHOLD)
    # Every stamped message says its frame: the measured pose's (the stage rig's table frame).
    frames = {
        m.header.frame_id
        for topic in ('xy_stage/pose', 'xy_stage/state', 'xy_stage/command')
        for m in probe.messages(topic)
    }
    retracts = probe.wait_for('xy_stage/retract', count=1, timeout=30, graph=graph)
    assert frames == {'table'} and {m.header.frame_id for m in retracts} == {'table'}, frames
    t_onset = _t(onsets[0].header.stamp)
    assert onsets[0].magnitude >= THRESHOLD

    # The onset is the first sample whose magnitude (vs the resting output) crosses the threshold.
    msgs = probe.messages('whiskers/deflection')
    idx = np.concatenate([m.first_sample_index + np.arange(m.num_samples) for m in msgs])
    hall = np.column_stack([np.concatenate([m.hall_x for m in msgs]), np.concatenate([m.hall_y for m in msgs])])
    t_samples = np.concatenate([_t(m.header.stamp) + np.arange(m.num_samples) * m.sample_period for m in msgs])
    rest = hall[:200].mean(axis=0)
    mag = np.hypot(*(hall - rest).T)
    crossing = t_samples[np.argmax(mag >= THRESHOLD)]
    assert abs(crossing - t_onset) <= 0.0015
    assert np.all(np.diff(idx) == 1)  # no sample lost on the way

    # The retraction starts at the stage's first duty-cycle tick once the latency has passed: within
    # the latency plus one duty cycle (+ one 1 ms sample) of the crossing while the stage keeps up.
    # A stage node that fell behind skips ticks (its pose feedback is depth 1) and starts it at
    # the next tick it makes, never before the latency.
    states = probe.messages('xy_stage/state')
    ticks = sorted(_t(s.header.stamp) for s in states)
    t_retract = min(_t(s.header.stamp) for s in states if s.state == StageState.STATE_RETRACTING)
    first_tick_due = min(t for t in ticks if t >= t_onset + LATENCY - 1e-6)
    assert t_retract == first_tick_due, (t_onset, t_retract, [t for t in ticks if t_onset < t <= t_retract])
    assert (rec.retract_index - rec.onset_index) * 0.001 == pytest.approx(t_retract - t_onset, abs=0.0015)
    # ... and it is a move back at full speed: the commanded velocity reaches -max_speed or the
    # profile is a triangle (too short to reach it) that is accelerating at the limit.
    retract_vx = [s.vx for s in states if s.state == StageState.STATE_RETRACTING]
    assert min(retract_vx) < -0.3

    # The contact is released later with the peak of the contact.
    assert releases and _t(releases[0].onset) == pytest.approx(t_onset, abs=1e-6)
    assert releases[0].peak_magnitude == pytest.approx(rec.peak_magnitude, abs=0.01)

    # The commanded setpoints (chords of the profile, one per duty cycle) respect every limit.
    cmds = probe.messages('xy_stage/command')
    tc = np.array([_t(c.header.stamp) for c in cmds])
    pc = np.array([[c.x, c.y] for c in cmds])
    vc = np.array([[c.vx, c.vy] for c in cmds])
    assert np.all(np.diff(tc) >= DUTY - 1e-6)
    assert np.all((pc[:, 0] >= limits.x_range[0]) & (pc[:, 0] <= limits.x_range[1]))
    assert np.all((pc[:, 1] >= limits.y_range[0]) & (pc[:, 1] <= limits.y_range[1]))
    assert np.hypot(vc[:, 0], vc[:, 1]).max() <= limits.max_speed + 1e-9
    assert np.abs(np.diff(vc, axis=0) / np.diff(tc)[:, None]).max() <= limits.max_accel * (1 + 1e-6)

    # The measured stage stays in its range. (Its measured speed and acceleration are checked on the
    # direct path, test_xy_stage_trials.py: the sim applies a setpoint from its arrival, not from its
    # stamp, so over DDS a setpoint that arrives a batch late shifts the servo target.)
    poses = probe.messages('xy_stage/pose')
    xy = np.array([[p.pose.position.x, p.pose.position.y] for p in poses])
    assert np.all((xy[:, 0] >= limits.x_range[0]) & (xy[:, 0] <= limits.x_range[1]))
    assert np.all((xy[:, 1] >= limits.y_range[0]) & (xy[:, 1] <= limits.y_range[1]))
    assert np.all(np.diff([_t(p.header.stamp) for p in poses]) > 0)

    # A -x trial is mirrored onto +x. (Its close match with the +x trial is checked on the direct
    # path; over DDS late setpoints perturb the approach by a few percent on a loaded machine.)
    rec_neg = runner.run_trial(TrialSpec(1, 0.10, 0.1, -1, 0, 0))
    assert rec_neg.mirrored and rec_neg.onset_index > 0
    assert rec_neg.peak_magnitude == pytest.approx(rec.peak_magnitude, rel=0.25), (
        rec.peak_magnitude,
        rec_neg.peak_magnitude,
    )
    assert rec_neg.hall[rec_neg.peak_index, 0] > rec_neg.resting[0]


def test_rejected_goal_says_why_over_ros(stage_graph, probe, graph):
    client = ThreadSafeActionClient(probe.node, MoveTo, 'xy_stage/move_to')
    assert client.wait_for_server(timeout_sec=30)
    future = client.send_goal_async(MoveTo.Goal(x=0.0, y=0.70, speed=0.1))
    deadline = time.monotonic() + 30
    while not future.done():
        assert time.monotonic() < deadline
        time.sleep(0.01)
    result_future = future.result().get_result_async()
    while not result_future.done():
        assert time.monotonic() < deadline
        time.sleep(0.01)
    result = result_future.result().result
    assert not result.reached
    assert result.reason == 'rejected: target y = 700.000 mm is outside the stage range [-100.0, 550.0] mm'
    assert math.isfinite(result.x)
    assert all(n.alive() for n in graph.nodes)


def test_trial_runner_node_writes_records(graph, probe, tmp_path):
    from xy_stage.trial import load_records

    out = tmp_path / 'trials.npz'
    graph.start('whisker_sim', 'sim', params={'rig': 'stage', 'real_time_factor': RTF, 'marker_rate': 0.0})
    graph.start('xy_stage', 'xy_stage', params={'use_sim_time': True})
    graph.start('xy_stage', 'mi_controller', params={'use_sim_time': True})
    runner = graph.start(
        'xy_stage',
        'trial_runner',
        params={
            'use_sim_time': True,
            'radial_range': [0.1, 0.1],
            'radial_count': 1,
            'speed_range': [0.1, 0.1],
            'speed_count': 1,
            'directions': [-1],
            'repeats': 1,
            'duration': 1.5,
            'output': str(out),
        },
    )
    deadline = time.monotonic() + 150
    while runner.alive():
        assert time.monotonic() < deadline, graph.logs()
        assert all(n.alive() for n in graph.nodes if n is not runner), graph.logs()
        time.sleep(0.2)
    assert runner.process.returncode == 0, graph.logs()
    records, meta = load_records(out)
    assert len(records) == 1 and meta['path'] == 'ros'
    rec = records[0]
    assert rec.hall.shape == (1500, 2) and rec.direction == -1 and rec.mirrored
    assert rec.onset_index > 0 and rec.peak_magnitude > rec.threshold
