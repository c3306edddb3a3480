"""The decision node on a real DDS graph: same decisions as the offline tools on the same bag
(both methods; the tracking one fed the head's pose on arm/pose), clear errors for bad models,
run-time parameters with validation, reset service; with the simulator and the sweep node, the
tracking method's percepts carry the continuous position."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.duration import Duration
from rclpy.serialization import deserialize_message
from ros_harness import wait_until
from std_srvs.srv import Trigger

from whisker_common.qos import COMMAND, SENSOR_STREAM
from whisker_interfaces.msg import GroundTruth, Percept, Posterior, WhiskCycle, WhiskerDeflection
from whisker_perception import bagio, synthetic, training
from whisker_perception.confidence import ConfidenceMap
from whisker_perception.stopping import StoppingRule

SHAPES = [('hemicylinder_30', 0.03), ('hemicylinder_50', 0.05)]
RULE = StoppingRule(paradigm='free_response', threshold=0.45, deadline_whisks=6, forced=False)


@pytest.fixture(scope='module')
def data(tmp_path_factory):
    d = tmp_path_factory.mktemp('perception')
    train = synthetic.write_sweep_bag(d / 'train', shapes=SHAPES, seed=0, gain=0.04, noise=0.004)
    test = synthetic.write_sweep_bag(d / 'test', shapes=SHAPES, seed=50, gain=0.04, noise=0.004)
    model = training.train_model([train], out=d / 'model.npz', progress=False)
    other = synthetic.write_sweep_bag(d / 'train2', shapes=SHAPES, seed=30, gain=0.04, noise=0.004, offset=2.502)
    tracking = training.train_tracking_model([[train], [other]], out=d / 'tracking.npz', progress=False)
    return {
        'dir': d,
        'test': test,
        'model_path': d / 'model.npz',
        'model': model,
        'tracking_path': d / 'tracking.npz',
        'tracking_model': tracking,
    }


def node_params(model_path, rule=RULE, method='lepora2012'):
    return {
        'model_path': str(model_path),
        'paradigm': rule.paradigm,
        'threshold': rule.threshold,
        'deadline_whisks': rule.deadline_whisks,
        'forced': rule.forced,
        'interrogation_whisks': rule.interrogation_whisks,
        'method': method,
        'use_sim_time': True,
    }


#: Whisks the replay runs ahead of the decision node's posteriors at most: the node's whisk/cycle
#: queue (COMMAND, 100 deep) then holds every event it has not taken yet, with room to spare.
REPLAY_WINDOW_WHISKS = 20


def inputs(probe):
    """Publishers of the decision node's inputs and the subscription to its posteriors (they pace
    the replay), made before the node starts so that its subscriptions know them when they are made."""
    defl = probe.publisher(WhiskerDeflection, 'whiskers/deflection', SENSOR_STREAM)
    cyc = probe.publisher(WhiskCycle, 'whisk/cycle', COMMAND)
    pose = probe.publisher(PoseStamped, 'arm/pose', SENSOR_STREAM)
    posterior = probe.subscribe('perception/posterior', Posterior, COMMAND)
    return defl, cyc, pose, posterior


def connect(graph, endpoints):
    """Wait until the decision node and the probe's endpoints are matched; the three publishers."""
    defl, cyc, pose, posterior = endpoints

    def matched():
        assert all(n.alive() for n in graph.nodes), graph.logs()
        return (
            min(pub.get_subscription_count() for pub in (defl, cyc, pose)) >= 1 and posterior.get_publisher_count() >= 1
        )

    assert wait_until(matched, timeout=30), f'decision node did not match\n{graph.logs()}'
    return defl, cyc, pose


def pose_of(truth: GroundTruth) -> PoseStamped:
    """The head's pose as the tracking method needs it: the ground truth's head position."""
    msg = PoseStamped()
    msg.header.stamp = truth.header.stamp
    msg.pose.position = truth.head_in_object
    return msg


def replay(probe, graph, bag, defl, cyc, pose=None):
    """Publish the bag's deflections and whisk cycles in order, at most REPLAY_WINDOW_WHISKS whisks
    ahead of the decision node's posteriors (one per whisk).

    With ``pose``, the head's poses go first, all of them, and are acknowledged before: the node
    looks up the pose at a whisk's mid-time when the whisk's last deflection arrives, and its
    executor takes one message per topic and round, so a pose published next to that deflection
    could still be queued then.
    """
    if pose is not None:
        for _, _, raw in bagio.raw_messages(bag, [bagio.GROUND_TRUTH]):
            pose.publish(pose_of(deserialize_message(raw, GroundTruth)))
        assert pose.wait_for_all_acked(Duration(seconds=30)), f'arm/pose not acknowledged\n{graph.logs()}'
    types = {bagio.DEFLECTION: (WhiskerDeflection, defl), bagio.CYCLE: (WhiskCycle, cyc)}
    whisks = 0

    def caught_up() -> bool:
        assert all(n.alive() for n in graph.nodes), graph.logs()
        return whisks - len(probe.messages('perception/posterior')) <= REPLAY_WINDOW_WHISKS

    for topic, _, raw in bagio.raw_messages(bag, [bagio.DEFLECTION, bagio.CYCLE]):
        cls, pub = types[topic]
        msg = deserialize_message(raw, cls)
        if topic == bagio.CYCLE and msg.event == WhiskCycle.EVENT_CYCLE_END:
            whisks += 1
            assert wait_until(caught_up, timeout=30, poll=0.002), (
                f'{len(probe.messages("perception/posterior"))} posteriors after {whisks} whisks\n{graph.logs()}'
            )
        pub.publish(msg)


def test_online_decisions_equal_offline_decisions(data, graph, probe):
    offline = training.stream_decisions(data['model'], data['test'], RULE)
    assert any(d['class_index'] == -1 for d in offline) and any(d['class_index'] >= 0 for d in offline)
    probe.subscribe('perception/percept', Percept, COMMAND)
    endpoints = inputs(probe)
    graph.start('whisker_perception', 'decision', params=node_params(data['model_path']))
    defl, cyc, _ = connect(graph, endpoints)
    replay(probe, graph, data['test'], defl, cyc)
    probe.wait_for('perception/posterior', count=160, timeout=60, graph=graph)  # every whisk integrated
    percepts = probe.wait_for('perception/percept', count=len(offline), timeout=60, graph=graph)
    assert [(p.class_index, p.whisks_used) for p in percepts] == [(d['class_index'], d['whisks']) for d in offline]
    assert all(p.method == 'lepora2012' for p in percepts)
    assert [p.decision_index for p in percepts] == list(range(len(offline)))
    assert all(p.is_null == (p.class_index == -1) for p in percepts)
    assert all(p.paradigm == 'free_response' and p.deadline_whisks == 6 and not p.forced for p in percepts)
    posts = probe.messages('perception/posterior')
    assert len(posts) == 160  # one per whisk
    assert abs(sum(posts[0].probabilities) - 1.0) < 1e-9 and len(posts[0].class_names) == 8
    named = next(p for p in percepts if not p.is_null)
    model = data['model']
    assert named.class_name == model.classes.names[named.class_index]
    assert named.shape_diameter == pytest.approx(model.classes.centre_diameters[named.class_index])
    assert math.isfinite(named.position_mean) and named.position_std > 0 and 0 < named.shape_probability <= 1
    null = next(p for p in percepts if p.is_null)
    assert math.isnan(null.position_mean) and math.isnan(null.position_std) and math.isnan(null.shape_probability)
    assert named.confidence == named.shape_probability and math.isnan(null.confidence)  # the paper's: no map


def test_tracking_decisions_follow_the_head_pose_as_offline(data, graph, probe):
    """method tracking (the default), fed arm/pose: the offline tracking stream's decisions."""
    rule = StoppingRule(paradigm='free_response', threshold=0.6, deadline_whisks=6, forced=False)
    offline = training.stream_decisions(data['tracking_model'], data['test'], rule, method='tracking')
    probe.subscribe('perception/percept', Percept, COMMAND)
    endpoints = inputs(probe)
    params = node_params(data['tracking_path'], rule)
    del params['method']  # the default
    graph.start('whisker_perception', 'decision', params=params)
    defl, cyc, pose = connect(graph, endpoints)
    replay(probe, graph, data['test'], defl, cyc, pose)
    percepts = probe.wait_for('perception/percept', count=len(offline), timeout=60, graph=graph)
    assert [(p.class_index, p.whisks_used) for p in percepts] == [(d['class_index'], d['whisks']) for d in offline]
    assert all(p.method == 'tracking' for p in percepts)
    for p, d in zip(percepts, offline):
        if not p.is_null:
            assert p.position_mean == pytest.approx(d['position_mean'], abs=1e-6)
            assert p.position_std == pytest.approx(d['position_std'], abs=1e-6)
            assert p.shape_index == d['shape_index']
            # the model's confidence map (fitted across its two sessions) at the rule's threshold
            assert p.confidence == pytest.approx(d['confidence'], abs=1e-6) and 0 < p.confidence < 1
            assert p.confidence == pytest.approx(
                ConfidenceMap.of_model(data['tracking_model'])(p.shape_probability, 0.6), abs=1e-9
            )


def test_parameters_validated_at_run_time_and_reset(data, graph, probe):
    probe.subscribe('perception/percept', Percept, COMMAND)
    endpoints = inputs(probe)
    graph.start('whisker_perception', 'decision', params=node_params(data['model_path']))
    bad = Parameter(name='threshold', value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=1.5))
    res = probe.call(SetParameters, 'decision/set_parameters', SetParameters.Request(parameters=[bad]), timeout=30)
    assert not res.results[0].successful and 'Parameter threshold out of range' in res.results[0].reason
    missing = Parameter(
        name='model_path', value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value='/nonexistent/m.npz')
    )
    res = probe.call(SetParameters, 'decision/set_parameters', SetParameters.Request(parameters=[missing]))
    assert not res.results[0].successful and '/nonexistent/m.npz' in res.results[0].reason
    for name, value, why in (
        ('method', 'stationary', "parameter 'method' must be one of tracking, lepora2012"),
        ('motion_noise', -0.001, 'Parameter motion_noise out of range'),
    ):
        pv = (
            ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
            if isinstance(value, str)
            else ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
        )
        res = probe.call(
            SetParameters, 'decision/set_parameters', SetParameters.Request(parameters=[Parameter(name=name, value=pv)])
        )
        assert not res.results[0].successful and why in res.results[0].reason, res.results[0].reason
    good = Parameter(
        name='paradigm', value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value='interrogation')
    )
    res = probe.call(SetParameters, 'decision/set_parameters', SetParameters.Request(parameters=[good]))
    assert res.results[0].successful
    # interrogation after the default 10 whisks now: 160 whisks -> 16 decisions
    defl, cyc, _ = connect(graph, endpoints)
    replay(probe, graph, data['test'], defl, cyc)
    percepts = probe.wait_for('perception/percept', count=16, timeout=60, graph=graph)
    assert all(p.whisks_used == 10 and p.paradigm == 'interrogation' for p in percepts)
    reply = probe.call(Trigger, 'perception/reset', Trigger.Request())
    assert reply.success


def test_missing_or_corrupt_model_stops_with_error_naming_it(data, graph, tmp_path):
    corrupt = tmp_path / 'corrupt.npz'
    corrupt.write_bytes(b'garbage')
    for path, what in ((tmp_path / 'absent.npz', 'model file not found'), (corrupt, 'not a readable')):
        node = graph.start('whisker_perception', 'decision', name=f'decision_{path.stem}', params=node_params(path))
        node.process.wait(timeout=60)
        assert node.process.returncode != 0
        assert str(path) in node.output() and what in node.output()


def test_model_for_other_whiskers_stops_with_the_mismatch(data, graph, probe):
    endpoints = inputs(probe)
    node = graph.start('whisker_perception', 'decision', params=node_params(data['model_path']))
    defl, _, _ = connect(graph, endpoints)
    # Matched and reliable: one message reaches the node, which stops at once.
    defl.publish(
        WhiskerDeflection(
            whisker_names=['a', 'b'], sample_period=0.001, num_samples=1, hall_x=[0.0, 0.0], hall_y=[0.0, 0.0]
        )
    )
    node.process.wait(timeout=60)
    assert not node.alive() and node.process.returncode != 0
    out = node.output()
    assert str(data['model_path']) in out and "['r0w0', 'r0w1', 'r0w2', 'r0w3']" in out and "['a', 'b']" in out


def test_tracking_with_the_simulator_while_the_sweep_node_moves_the_head(graph, probe):
    """sim (G1) + whisk_generator + sweep + decision (method tracking, the reference model): percepts
    made while the head moves along the sweep carry the continuous position."""
    from whisker_perception.node_common import reference_model_path

    model = reference_model_path()
    probe.subscribe('perception/percept', Percept, COMMAND)
    probe.subscribe('arm/pose', PoseStamped, SENSOR_STREAM)
    graph.start(
        'whisker_sim',
        'sim',
        params={'rig': 'g1', 'object': 'hemicylinder_50', 'real_time_factor': 1.0, 'marker_rate': 0.0},
    )
    graph.start('whisker_sim', 'whisk_generator', params={'use_sim_time': True, 'frequency': 2.0})
    graph.start(
        'whisker_perception',
        'decision',
        params={
            'model_path': str(model),
            'method': 'tracking',
            'paradigm': 'interrogation',
            'interrogation_whisks': 2,
            'use_sim_time': True,
        },
    )
    # 30 mm at 3 mm/s: 10 s of simulated time, 20 whisks, toward -x as the reference model's sweeps
    graph.start(
        'whisker_bringup',
        'sweep',
        params={
            'start': [-0.120, 0.0, 0.130],
            'end': [-0.150, 0.0, 0.130],
            'sweep_speed': 0.003,
            'linger': 1.0,
            'use_sim_time': True,
        },
    )

    def stamp(msg) -> float:
        return msg.sec + msg.nanosec * 1e-9

    def during_sweep() -> list:
        """The percepts whose evidence the probe saw the head move through (more than 1 mm between
        the poses at the start and the end of their evidence); the probe's volatile subscription
        may miss the first poses, so only percepts inside the poses it has count."""
        poses = probe.messages('arm/pose')
        if len(poses) < 2:
            return []
        times = np.array([stamp(p.header.stamp) for p in poses])
        xs = np.array([p.pose.position.x for p in poses])

        def x_at(t: float) -> float:
            return float(xs[np.argmin(np.abs(times - t))])

        return [
            p
            for p in probe.messages('perception/percept')
            if times[0] <= stamp(p.evidence_start)
            and stamp(p.evidence_end) <= times[-1]
            and abs(x_at(stamp(p.evidence_end)) - x_at(stamp(p.evidence_start))) > 0.001
        ]

    probe.wait_for('perception/percept', timeout=150, graph=graph, predicate=lambda _: len(during_sweep()) >= 3)
    percepts = during_sweep()
    assert all(p.method == 'tracking' and not p.is_null and p.whisks_used == 2 for p in percepts)
    for p in percepts:
        assert math.isfinite(p.position_mean) and 0.0 <= p.position_mean <= 0.1, p
        assert p.position_std > 0 and 0 < p.shape_probability <= 1
