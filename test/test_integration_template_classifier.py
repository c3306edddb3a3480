"""The ``template_classifier`` node end to end on the stage rig, with real node processes.

Templates are built in the test from a 3 x 3 grid (radial distance x speed, both directions, one
repeat) of direct-path trials (:func:`xy_stage.trial.run_trials`, the ROS-free simulator) with the
perception templates library. Then ``sim`` (rig stage), ``xy_stage``, ``mi_controller`` and
``template_classifier`` run as processes; trials at grid points are driven over ROS
(:class:`xy_stage.trial_ros.RosTrialRunner`), and each must yield one
``perception/contact_percept`` whose radial distance and speed are the trial's.
"""

from __future__ import annotations

import time

import pytest

from whisker_common.qos import COMMAND
from whisker_interfaces.msg import ContactEvent, ContactPercept, StageState
from whisker_perception import templates, training
from whisker_sim.config import load_robot_config
from xy_stage.limits import load_stage_limits
from xy_stage.trial import ControlSettings, StageGeometry, TrialGrid, TrialSpec, run_trials
from xy_stage.trial_ros import RosTrialRunner

# The ROS trials are a closed loop through four processes (sim, stage controller, MI controller,
# classifier) on simulation time: a process that falls behind the simulation bends a trial (the
# retraction reaches the stage late and the pole pushes on), so this test also guards the
# stack's CPU use (a multi-threaded rclpy executor in the stage controller and in this probe
# kept a core busy each, and trials came out far from their templates now and then).
pytestmark = pytest.mark.timeout(240)

RADII = (0.08, 0.13, 0.18)
SPEEDS = (0.036, 0.126, 0.216)
RTF = 1.0

# (radial distance, speed, direction) of the trials over ROS: every radial distance and speed,
# both directions (a -x trial must be mirrored to match the templates). Left out: fast trials
# near the middle of the whisker (0.13 m at 0.216 m/s), whose deflection plateaus for ~100 ms
# before the whisker slips off or not (a bifurcation the simulator resolves differently from
# run to run), so their peak, and with it the alignment, is not reproducible.
ROS_TRIALS = (
    (0.08, 0.036, 1),
    (0.18, 0.036, -1),
    (0.13, 0.126, -1),
    (0.08, 0.126, 1),
    (0.13, 0.036, -1),
    (0.18, 0.216, 1),
)


@pytest.fixture(scope='module')
def template_file(tmp_path_factory):
    records = run_trials(TrialGrid(RADII, SPEEDS, directions=(1, -1), repeats=1), seed=0)
    trials, speeds, radii = training.record_trials(records)
    ts = templates.build_templates(trials, speeds, radii)
    return ts, ts.save(tmp_path_factory.mktemp('templates') / 'stage_3x3.npz')


def test_contact_percept_per_trial_with_radial_distance_and_speed(template_file, graph, probe):
    ts, path = template_file
    assert ts.name == '3x3' and ts.templates.shape == (9, 651, 2)
    probe.subscribe('xy_stage/state', StageState)
    probe.subscribe('mi/contact', ContactEvent, qos=COMMAND)
    probe.subscribe('perception/contact_percept', ContactPercept, qos=COMMAND)
    # The ideal robot, as the templates' direct-path trials: this test is about the node (it must
    # classify as the offline tools do), not about the calibrated robot's trial-to-trial creep.
    graph.start(
        'whisker_sim',
        'sim',
        params={'rig': 'stage', 'real_time_factor': RTF, 'marker_rate': 0.0, 'variability_profile': 'ideal'},
    )
    graph.start('xy_stage', 'xy_stage', params={'use_sim_time': True})
    graph.start('xy_stage', 'mi_controller', params={'use_sim_time': True})
    graph.start('whisker_perception', 'template_classifier', params={'use_sim_time': True, 'template_path': str(path)})
    probe.wait_for('xy_stage/state', count=10, timeout=90, graph=graph)
    config = load_robot_config()
    runner = RosTrialRunner(
        probe.node,
        limits=load_stage_limits(config),
        settings=ControlSettings.from_defaults(),
        geometry=StageGeometry.from_robot_config(config),
        quantisation=config.stage_rig.hall.quantisation,
        timeout=90,
    )
    results = []
    for i, (r, v, d) in enumerate(ROS_TRIALS):
        n_onsets = len(_onsets(probe))
        rec = runner.run_trial(TrialSpec(i, r, v, d, 0, i))
        onsets = _onsets(probe)[n_onsets:]
        assert rec.onset_index > 0 and onsets, f'no contact in trial {(r, v, d)}'
        results.append((r, v, d, rec, _ns(onsets[0].onset)))
    # Every onset gets its percept (peak_search_s + 325 ms later); a trial whose whisker slips and
    # touches again has two onsets.
    n_onsets = len(_onsets(probe))
    percepts = probe.wait_for('perception/contact_percept', count=n_onsets, timeout=30, graph=graph)
    time.sleep(1.0)
    assert len(probe.messages('perception/contact_percept')) == n_onsets >= len(ROS_TRIALS)

    summary = []
    for r, v, d, rec, t_onset in results:
        # The trial's percept: aligned at the deflection peak after its first onset, within the
        # search window, at the peak of the trial record (the same samples, recorded by the runner).
        mine = [p for p in percepts if 0 < _ns(p.peak_time) - t_onset < 0.5e9]
        assert len(mine) == 1, (r, v, d)
        p = mine[0]
        summary.append((r, v, d, round(p.radial_distance, 3), round(p.speed, 3), round(p.sse, 3)))
        assert abs((_ns(p.peak_time) - t_onset) * 1e-6 - (rec.peak_index - rec.onset_index)) <= 2, (r, v, d)
        # The node classifies the trial exactly as the offline tools do on the recorded trial.
        trial, _, _ = training.record_trials([rec])
        win, err = ts.classify(trial)
        assert int(win[0]) == p.template_index and p.template_set == '3x3' and p.estimator == 'nearest'
        assert p.sse == pytest.approx(float(err[0]), rel=0.05, abs=1e-3)
    print('trial (r, v, direction) -> percept (r, v, SSE):', summary)

    # Radial distance and speed right for all but at most one trial (levels 50 mm and 90 mm/s apart),
    # the -x trials included (mirrored as the templates are).
    ok_r = sum(abs(pr - r) < 1e-9 for r, _, _, pr, _, _ in summary)
    ok_v = sum(abs(pv - v) < 1e-9 for _, v, _, _, pv, _ in summary)
    assert ok_r >= len(ROS_TRIALS) - 1 and ok_v >= len(ROS_TRIALS) - 1, summary
    assert sum(d < 0 and abs(pr - r) < 1e-9 and abs(pv - v) < 1e-9 for r, v, d, pr, pv, _ in summary) >= 2, summary


def _onsets(probe) -> list[ContactEvent]:
    return [c for c in probe.messages('mi/contact') if c.kind == ContactEvent.KIND_ONSET]


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec
