"""The Foxglove viewer bridge beside the simulator (real processes, a real WebSocket client).

* A client speaking the Foxglove WebSocket protocol gets ``serverInfo`` (with the time
  capability) and ``advertise``, subscribes, and receives binary message data: Hall blocks on
  ``/viewer/hall`` logged at exactly the simulation stamps of the ``whiskers/deflection``
  messages a probe receives, with their sample means; scene updates on ``/viewer/scene`` whose
  entities (four whiskers, contacts, head, object) are stamped with the markers' simulation
  time; ``/sim/ground_truth`` forwarded as CDR at its header stamp, thinned to ``state_rate``;
  the server's time in simulation time.
* The bridge takes ``whiskers/deflection`` only while a client watches ``/viewer/hall``.
* A port out of range and a port in use each stop the bridge with exit code 2 and one line.
"""

from __future__ import annotations

import json
import re
import socket

import numpy as np
import pytest
from foxglove_client import FoxgloveClient, scene_entities
from rclpy.serialization import deserialize_message
from ros_harness import wait_until

from whisker_interfaces.msg import GroundTruth, WhiskerDeflection

PERIOD_NS = 1_000_000
STATE_RATE = 20.0


def bridge_port(node, *, timeout: float = 30.0) -> int:
    """The port the bridge logged (it was started with port 0: any free port)."""
    found: list[int] = []

    def logged() -> bool:
        match = re.search(r'ws://127\.0\.0\.1:(\d+)', node.output())
        if match:
            found.append(int(match.group(1)))
        return bool(found) or not node.alive()

    assert wait_until(logged, timeout=timeout) and found, f'no server address logged:\n{node.output()}'
    return found[0]


def test_bridge_serves_the_scene_and_hall_samples_at_the_sims_stamps(graph, probe):
    graph.start('whisker_sim', 'sim', params={'real_time_factor': 1.0, 'marker_rate': 20.0})
    bridge = graph.start(
        'whisker_bringup', 'viewer_bridge', params={'port': 0, 'state_rate': STATE_RATE, 'discovery_period_s': 0.2}
    )
    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    with FoxgloveClient(f'ws://127.0.0.1:{bridge_port(bridge)}') as client:
        assert client.subprotocol == 'foxglove.sdk.v1'
        client.wait(
            lambda: (
                client.server_info is not None
                and {'/viewer/scene', '/viewer/hall', '/sim/ground_truth'} <= set(client.channels)
            ),
            timeout=20,
            what='serverInfo and advertise of the channels',
        )
        assert 'time' in client.server_info['capabilities']
        hall_channel, truth_channel = client.channels['/viewer/hall'], client.channels['/sim/ground_truth']
        assert hall_channel['encoding'] == 'json'
        assert client.channels['/viewer/scene']['schemaName'] == 'foxglove.SceneUpdate'
        assert (truth_channel['encoding'], truth_channel['schemaEncoding'], truth_channel['schemaName']) == (
            'cdr',
            'ros2msg',
            'whisker_interfaces/msg/GroundTruth',
        )
        # Nothing is taken from the graph before a viewer subscribes (the probe receives already).
        probe.wait_for('whiskers/deflection', count=1, timeout=20, graph=graph)
        assert probe.node.count_subscribers('whiskers/deflection') == 1

        client.subscribe('/viewer/hall', '/viewer/scene', '/sim/ground_truth')
        client.wait(
            lambda: (
                len(client.messages('/viewer/hall')) >= 30
                and len(client.messages('/viewer/scene')) >= 3
                and len(client.messages('/sim/ground_truth')) >= 5
                and client.times_ns
            ),
            timeout=20,
            what='hall, scene, ground truth and time',
        )
        assert wait_until(lambda: probe.node.count_subscribers('whiskers/deflection') == 2, timeout=10)

        # Hall: one block per 10-sample message (100 Hz), logged at the message's sim stamp, the block mean.
        sent = {
            m.first_sample_index: m
            for m in probe.wait_for(
                'whiskers/deflection',
                predicate=lambda msgs: (
                    bool(msgs)
                    and msgs[-1].first_sample_index
                    >= max(json.loads(r.payload)['first_sample_index'] for r in client.messages('/viewer/hall'))
                ),
                timeout=10,
                graph=graph,
            )
        }
        matched = 0
        for frame in client.messages('/viewer/hall'):
            block = json.loads(frame.payload)
            msg = sent.get(block['first_sample_index'])
            if msg is None:  # sent before the probe's subscription matched
                continue
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            assert frame.log_time_ns == stamp == block['timestamp']['sec'] * 1_000_000_000 + block['timestamp']['nsec']
            assert block['samples'] == msg.num_samples == 10
            w = len(msg.whisker_names)
            x = np.asarray(msg.hall_x, dtype=np.float64).reshape(msg.num_samples, w)
            for i, name in enumerate(msg.whisker_names):
                got = block['whiskers'][name]
                # 7 significant digits: what float32 samples carry.
                assert got['x'] == pytest.approx(x[:, i].mean(), rel=1e-6)
                assert (got['x_min'], got['x_max']) == pytest.approx((x[:, i].min(), x[:, i].max()), rel=1e-6)
            matched += 1
        assert matched >= 20, f'only {matched} hall blocks matched a probe message'

        # Scene: the markers' entities, stamped with the sim time of the batch's last sample.
        message_ends = {
            m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec + (m.num_samples - 1) * PERIOD_NS
            for m in sent.values()
        }
        for frame in client.messages('/viewer/scene'):
            entities = scene_entities(frame.payload)
            ids = {e.id for e in entities}
            assert {'whiskers/0', 'whiskers/1', 'whiskers/2', 'whiskers/3', 'contacts/0'} <= ids, ids
            assert any(i.startswith('head/') for i in ids) and any(i.startswith('object_surface/') for i in ids), ids
            assert {e.frame_id for e in entities} == {'world'}
            assert {e.stamp_ns for e in entities} == {frame.log_time_ns}
            assert next(e for e in entities if e.id == 'whiskers/0').primitives['lines'] == 1
        assert sum(f.log_time_ns in message_ends for f in client.messages('/viewer/scene')) >= 2

        # Forwarded state topic: log time = header stamp, at most STATE_RATE per simulated second.
        times = []
        for frame in client.messages('/sim/ground_truth'):
            truth = deserialize_message(frame.payload, GroundTruth)
            assert frame.log_time_ns == truth.header.stamp.sec * 1_000_000_000 + truth.header.stamp.nanosec
            times.append(frame.log_time_ns)
        slot = round(1e9 / STATE_RATE)  # one message per slot of 1 / STATE_RATE simulated seconds
        assert np.all(np.diff([t // slot for t in times]) >= 1) and max(np.diff(times)) <= 2 * slot, times

        # The server's clock is the simulation's (seconds since the sim started, not the epoch).
        assert 0 < client.times_ns[-1] <= max(r.log_time_ns for r in client.received) + 10**9

        # Unsubscribed: the bridge lets go of the 1 kHz stream.
        client.unsubscribe_all()
        assert wait_until(lambda: probe.node.count_subscribers('whiskers/deflection') == 1, timeout=10)
    assert bridge.alive(), bridge.output()


def test_bad_port_and_port_in_use_stop_the_bridge_with_one_line(graph):
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        cases = [
            (
                graph.start('whisker_bringup', 'viewer_bridge', name='bridge_range', params={'port': 70000}),
                "parameter 'port' = 70000 is not allowed",
            ),
            (
                graph.start('whisker_bringup', 'viewer_bridge', name='bridge_taken', params={'port': port}),
                f'cannot serve on 127.0.0.1:{port}: the port is in use',
            ),
        ]
        for node, expected in cases:
            code = node.process.wait(timeout=60)
            out = node.output()
            lines = [line for line in out.splitlines() if line.strip()]
            assert code == 2 and 'Traceback' not in out and len(lines) == 1, out
            assert lines[0].startswith('[viewer_bridge] error: '), out
            assert expected in lines[0], out
