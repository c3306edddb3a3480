"""The viewer bridge's conversions (whisker_bringup.viewer), layouts and graph option, without a graph.

Markers are the simulator's own (``whisker_sim.messages.marker_array`` of a real
``WhiskerSimulator``), messages are serialized by rclpy, the server is a real Foxglove server
on a real socket.
"""

from __future__ import annotations

import json
import math
import socket

import numpy as np
import pytest
import yaml
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from rclpy.serialization import serialize_message
from visualization_msgs.msg import Marker

from whisker_bringup import viewer, viewer_layouts
from whisker_bringup.bag.msgdef import message_definition
from whisker_bringup.graph import VIEWER_NODE, load_graph, with_viewer
from whisker_bringup.launcher import Launcher
from whisker_common.package_files import config_file, load_defaults
from whisker_interfaces.msg import ContactEvent, GroundTruth, StageState, WhiskerDeflection
from whisker_sim.messages import deflection_message, marker_array
from whisker_sim.simulator import WhiskerSimulator

NS = 1_000_000_000


# ----------------------------------------------------------------------------- stamps


@pytest.mark.parametrize('msg', [GroundTruth(), ContactEvent(), StageState()], ids=lambda m: type(m).__name__)
def test_the_header_stamp_is_read_from_the_serialized_bytes(msg):
    msg.header.stamp = Time(sec=12, nanosec=345_678_901)
    msg.header.frame_id = 'world'
    assert viewer.cdr_stamp_ns(serialize_message(msg)) == 12 * NS + 345_678_901
    assert viewer.cdr_stamp_ns(b'\x00\x01') is None


@pytest.mark.parametrize(
    ('type_name', 'leads'),
    [
        ('whisker_interfaces/msg/GroundTruth', True),
        ('whisker_interfaces/msg/ContactEvent', True),  # constants first, then the header
        ('whisker_interfaces/msg/WhiskCycle', True),
        ('rosgraph_msgs/msg/Clock', True),  # builtin_interfaces/Time first
        ('geometry_msgs/msg/PoseStamped', True),
        ('std_msgs/msg/String', False),
        ('geometry_msgs/msg/Point', False),
    ],
)
def test_which_definitions_start_with_a_stamp(type_name, leads):
    assert viewer.stamp_leads(message_definition(type_name)) is leads


def test_the_rate_limiter_keeps_one_message_per_slot_and_restarts_when_time_goes_back():
    limiter = viewer.RateLimiter(20.0)  # slots of 50 ms
    times = [t * 10_000_000 for t in range(16, 41)]  # 160 ms ... 400 ms every 10 ms
    admitted = [t for t in times if limiter.admit(t)]
    assert admitted == [160_000_000, 200_000_000, 250_000_000, 300_000_000, 350_000_000, 400_000_000]
    assert limiter.admit(10_000_000)  # a reset: back to the start
    assert not limiter.admit(20_000_000)
    assert all(viewer.RateLimiter(0.0).admit(t) for t in times)  # 0: everything
    with pytest.raises(ValueError):
        viewer.RateLimiter(math.nan)


# ----------------------------------------------------------------------------- Hall


def _stream(n_messages: int, *, per_message: int = 10, whiskers: int = 4, start: int = 0, seed: int = 0):
    """(first index, stamp, hall) of consecutive messages, stamped as the sim does: (index + 1) ms."""
    rng = np.random.default_rng(seed)
    hall = 2.5 + 0.01 * rng.standard_normal((n_messages * per_message, whiskers, 2)).astype(np.float32)
    for k in range(n_messages):
        first = start + k * per_message
        yield first, (first + 1) * 1_000_000, hall[k * per_message : (k + 1) * per_message], hall


def test_hall_blocks_of_one_message_are_the_messages_means_at_their_stamps():
    decimator = viewer.HallDecimator(viewer.hall_block_samples(100.0, 0.001))
    assert decimator.block == 10
    for first, stamp, part, _ in _stream(5):
        (block,) = decimator.add(part, first_sample_index=first, stamp_ns=stamp, sample_period_ns=1_000_000)
        assert (block.stamp_ns, block.first_sample_index, block.samples) == (stamp, first, 10)
        np.testing.assert_allclose(block.mean, part.astype(np.float64).mean(axis=0))
        np.testing.assert_array_equal(block.low, part.min(axis=0))
        np.testing.assert_array_equal(block.high, part.max(axis=0))


def test_hall_blocks_span_messages_align_on_sample_indices_and_drop_what_is_incomplete():
    decimator = viewer.HallDecimator(viewer.hall_block_samples(25.0, 0.001))  # 40 samples
    blocks = []
    # Joins at sample 30: block 0 (0..39) is incomplete and dropped; 40..79 and 80..119 come out.
    for first, stamp, part, hall in _stream(9, start=30):
        blocks += decimator.add(part, first_sample_index=first, stamp_ns=stamp, sample_period_ns=1_000_000)
    assert [(b.first_sample_index, b.stamp_ns) for b in blocks] == [(40, 41_000_000), (80, 81_000_000)]
    np.testing.assert_allclose(blocks[0].mean, hall[10:50].astype(np.float64).mean(axis=0), rtol=1e-12)
    # A lost message (a gap) drops the block it falls in; the next whole block still comes out.
    decimator.reset()
    got = []
    for first, stamp, part, _ in _stream(12):
        if first == 50:
            continue
        got += [
            b.first_sample_index
            for b in decimator.add(part, first_sample_index=first, stamp_ns=stamp, sample_period_ns=1_000_000)
        ]
    assert got == [0, 80]


@pytest.mark.parametrize(
    ('names', 'frame'), [(['r0w0', 'r0w1', 'r0w2', 'r0w3'], 'world'), (['w0'], 'w'), (['a', 'bb', 'ccc'], 'head_frame')]
)
def test_deflection_messages_are_read_from_their_bytes(names, frame):
    rng = np.random.default_rng(len(names))
    hall = (2.5 + 0.01 * rng.standard_normal((10, len(names), 2))).astype(np.float32)
    msg = deflection_message(
        hall,
        first_sample_index=12_340,
        stamp_ns=12 * NS + 341_000_000,
        sample_period=0.001,
        whisker_names=names,
        frame_id=frame,
    )
    read = viewer.DeflectionReader()
    for _ in range(2):  # the second time with the names remembered
        got = read(serialize_message(msg))
        assert (got.stamp_ns, got.whisker_names, got.sample_period, got.first_sample_index) == (
            12 * NS + 341_000_000,
            tuple(names),
            0.001,
            12_340,
        )
        np.testing.assert_array_equal(got.hall, hall)
    other = deflection_message(
        hall[:, :1], first_sample_index=0, stamp_ns=1, sample_period=0.002, whisker_names=['zz'], frame_id=frame
    )
    assert read(serialize_message(other)).whisker_names == ('zz',)  # other names: read again
    with pytest.raises(ValueError):
        read(b'\x00\x01')
    short = WhiskerDeflection(whisker_names=names, num_samples=10)
    with pytest.raises(ValueError, match='10 samples'):
        read(serialize_message(short))


def test_the_hall_json_names_every_whisker_at_the_blocks_stamp():
    decimator = viewer.HallDecimator(10)
    first, stamp, part, _ = next(_stream(1, whiskers=2))
    (block,) = decimator.add(part, first_sample_index=first, stamp_ns=stamp, sample_period_ns=1_000_000)
    message = json.loads(viewer.hall_json(block, ['w0', 'w1']))
    assert message['timestamp'] == {'sec': 0, 'nsec': 1_000_000}
    assert message['first_sample_index'] == 0 and message['samples'] == 10
    assert set(message['whiskers']) == {'w0', 'w1'}
    w1 = message['whiskers']['w1']
    assert set(w1) == {'x', 'y', 'x_min', 'x_max', 'y_min', 'y_max'}
    assert w1['x_min'] <= w1['x'] <= w1['x_max'] and w1['y_min'] <= w1['y'] <= w1['y_max']
    assert w1['y'] == pytest.approx(float(part[:, 1, 1].astype(np.float64).mean()), rel=1e-6)
    assert w1['x_max'] == pytest.approx(float(part[:, 1, 0].max()), rel=1e-6)
    # Not a number is null (JSON has no NaN), the rest stays.
    bad = viewer.HallDecimator(10).add(
        np.full((10, 1, 2), np.nan), first_sample_index=0, stamp_ns=1, sample_period_ns=1
    )[0]
    assert json.loads(viewer.hall_json(bad, ['w0']))['whiskers']['w0']['x'] is None


# ----------------------------------------------------------------------------- the scene


def _sim_markers(rig: str = 'g1', stamp_ns: int = 3 * NS + 5):
    sim = WhiskerSimulator(rig=rig)
    contacts = np.array([[0.01, 0.02, 0.03], [0.04, 0.05, 0.06]])
    msg = marker_array(
        sim.whisker_polylines(),
        [True] + [False] * (len(sim.whisker_names) - 1),
        contacts,
        sim.scene_markers(),
        stamp_ns=stamp_ns,
        frame_id='world',
    )
    return sim, msg


def test_the_sims_markers_become_entities_of_the_whole_scene():
    sim, msg = _sim_markers()
    update = viewer.SceneConverter().update(msg.markers)
    assert update.delete_all and update.stamp_ns == 3 * NS + 5 and update.deletions == ()
    entities = {e.id: e for e in update.entities}
    assert set(entities) == {
        'whiskers/0',
        'whiskers/1',
        'whiskers/2',
        'whiskers/3',
        'contacts/0',
        'head/0',
        'object_base/1',
        'object_surface/2',
    }
    assert {e.frame_id for e in update.entities} == {'world'}
    assert {e.stamp_ns for e in update.entities} == {update.stamp_ns}
    (line,) = entities['whiskers/0'].primitives
    assert line.kind == 'line_strip' and line.size[0] == pytest.approx(0.001)
    np.testing.assert_allclose(line.points, sim.whisker_polylines()[0])
    assert line.color != entities['whiskers/1'].primitives[0].color  # touching: orange
    spheres = entities['contacts/0'].primitives
    assert [p.kind for p in spheres] == ['sphere', 'sphere']
    np.testing.assert_allclose([p.position for p in spheres], [[0.01, 0.02, 0.03], [0.04, 0.05, 0.06]])
    assert entities['head/0'].primitives[0].kind == 'cylinder'
    assert entities['object_base/1'].primitives[0].kind == 'cube'
    shape = next(s for s in sim.scene_markers() if s['name'] == 'object_base')
    np.testing.assert_allclose(entities['object_base/1'].primitives[0].position, shape['position'])
    np.testing.assert_allclose(entities['object_base/1'].primitives[0].size, shape['size'])


def test_the_stage_scene_has_the_pole():
    _, msg = _sim_markers('stage')
    ids = {e.id for e in viewer.SceneConverter().update(msg.markers).entities}
    assert {'whiskers/0', 'contacts/0', 'follicle_case/0', 'pole/1'} == ids


def _marker(action: int, *, ns: str = 'm', id_: int = 0, type_: int = Marker.CUBE) -> Marker:
    m = Marker(ns=ns, id=id_, type=type_, action=action)
    m.header.frame_id = 'world'
    m.header.stamp = Time(sec=1, nanosec=0)
    m.pose.orientation.w = 1.0
    return m


def test_marker_actions_follow_rviz():
    converter = viewer.SceneConverter()
    # Markers before a DELETEALL are gone with it; DELETE removes one id; arrows are skipped.
    update = converter.update(
        [
            _marker(Marker.ADD, id_=1),
            _marker(Marker.DELETEALL),
            _marker(Marker.ADD, id_=2),
            _marker(Marker.ADD, id_=3),
            _marker(Marker.DELETE, id_=3),
            _marker(Marker.ADD, id_=4, type_=Marker.ARROW),
        ]
    )
    assert update.delete_all and [e.id for e in update.entities] == ['m/2'] and update.deletions == ('m/3',)
    assert converter.skipped == {Marker.ARROW: 1}
    assert converter.update([]) is None


def test_list_markers_are_placed_by_the_markers_pose():
    m = _marker(Marker.ADD, type_=Marker.SPHERE_LIST)
    m.pose.position.x = 1.0
    m.pose.orientation.z, m.pose.orientation.w = math.sin(math.pi / 4), math.cos(math.pi / 4)  # 90 deg about z
    m.points = [Point(x=1.0, y=0.0, z=0.0)]
    m.scale.x = m.scale.y = m.scale.z = 0.01
    (p,) = viewer.SceneConverter().update([m]).entities[0].primitives
    np.testing.assert_allclose(p.position, [1.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(viewer.rotate((0.0, 0.0, 0.0, 1.0), (1.0, 2.0, 3.0)), (1.0, 2.0, 3.0))


def test_the_foxglove_scene_update_encodes_every_entity():
    _, msg = _sim_markers()
    update = viewer.SceneConverter().update(msg.markers)
    data = viewer.foxglove_scene_update(update).encode()
    for entity in update.entities:
        assert entity.id.encode() in data
    assert b'world' in data


# ----------------------------------------------------------------------------- the server


def test_a_port_in_use_or_out_of_range_is_one_sentence():
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(viewer.ViewerConfigError, match=f'cannot serve on 127.0.0.1:{port}: the port is in use'):
            viewer.start_server(host='127.0.0.1', port=port, name='test')
    with pytest.raises(viewer.ViewerConfigError, match='port 70000 is out of range'):
        viewer.start_server(host='127.0.0.1', port=70000, name='test')
    server = viewer.start_server(host='127.0.0.1', port=0, name='test')
    try:
        assert server.port > 0
    finally:
        server.stop()


# ----------------------------------------------------------------------------- layouts and graphs


def test_the_committed_layouts_are_the_generated_ones():
    assert viewer_layouts.main(['--check']) == 0, 'run python -m whisker_bringup.viewer_layouts'


def _paths(layout: dict) -> set[str]:
    topics = set()
    for config in layout['configById'].values():
        topics |= set(config.get('topics', {}))
        topics |= {p['value'].split('.', 1)[0] for p in config.get('paths', [])}
        if 'topicPath' in config:
            topics.add(config['topicPath'])
    return topics


def test_the_live_layouts_use_what_the_bridge_serves_and_the_bag_layout_what_bags_hold():
    bridge = load_defaults('whisker_bringup', 'viewer_bridge')
    served = {'/viewer/scene', '/viewer/hall'} | {'/' + t for t in bridge['topics'] + bridge['state_topics'] if t}
    for name in ('live_demo', 'live_stage'):
        assert _paths(viewer_layouts.LAYOUTS[name]()) <= served, name
    demo = yaml.safe_load(config_file('whisker_bringup', 'demo.yaml').read_text())
    recorded = {t if t.startswith('/') else '/' + t for t in demo['recorder']['ros__parameters']['topics']}
    assert _paths(viewer_layouts.bag()) <= recorded | {'/whiskers/markers'}


def test_every_plotted_path_names_a_field_of_its_message():
    from geometry_msgs.msg import PoseStamped

    from whisker_interfaces.msg import Percept, Posterior

    types = {
        '/perception/percept': Percept,
        '/perception/posterior': Posterior,
        '/arm/pose': PoseStamped,
        '/xy_stage/state': StageState,
        '/sim/ground_truth': GroundTruth,
        '/mi/contact': ContactEvent,
        '/whiskers/deflection': WhiskerDeflection,
    }
    hall_fields = set(viewer.HALL_SCHEMA['properties']['whiskers']['additionalProperties']['properties'])
    whiskers = {*viewer_layouts.G1_WHISKERS, viewer_layouts.STAGE_WHISKER}
    for name, make in viewer_layouts.LAYOUTS.items():
        for config in make()['configById'].values():
            for series in config.get('paths', []):
                topic, _, path = series['value'].partition('.')
                fields = [f.split('[')[0] for f in path.split('.')]
                if topic == viewer_layouts.HALL:
                    assert fields[0] == 'whiskers' and fields[1] in whiskers and fields[2] in hall_fields, series
                    continue
                value = types[topic]()
                for f in fields:
                    assert hasattr(value, f), f'{name}: {series["value"]}: no field {f}'
                    value = getattr(value, f)


def test_the_viewer_joins_any_graph_once():
    graph = load_graph('stage')
    watched = with_viewer(graph)
    assert watched.nodes == (*graph.nodes, VIEWER_NODE) and with_viewer(watched) == watched
    launcher = Launcher('demo', viewer=True, overrides={'viewer_bridge': {'port': 9000}})
    assert [n.name for n in launcher.graph.nodes][-1] == 'viewer_bridge'
    with pytest.raises(ValueError, match='viewer_bridge'):
        Launcher('demo', overrides={'viewer_bridge': {'port': 9000}})
