"""The demo end to end: real node processes, a real bag read back by an independent reader."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path


def by_topic(reader, topic):
    return [c for c in reader.connections if c.topic == topic]


def test_demo_perceives_records_and_reports(tmp_path):
    from ros_harness import package_executable, project_typestore
    from rosbags.highlevel import AnyReader

    from whisker_bringup.bag import open_bag

    bag_dir = tmp_path / 'demo_bag'
    result = subprocess.run(
        # The video (about a minute of rendering) is checked below on a part of the bag.
        [str(package_executable('whisker_bringup', 'demo')), '--out', str(bag_dir), '--timeout', '240', '--no-video'],
        capture_output=True,
        text=True,
        timeout=300,
    )
    out = result.stdout
    assert result.returncode == 0, out[-4000:] + result.stderr[-2000:]
    live = re.findall(r'\[sweep\].*percept #\d+: (null decision|shape \d+ mm)', out)
    summary_path = Path(re.search(r'\[demo\] percepts: (\S+)', out).group(1))
    summary = json.loads(summary_path.read_text())
    assert f'[demo] bag:      {bag_dir}' in out
    # 200 whisks of sweep, at most 10 whisks (the deadline) per decision.
    assert 18 <= summary['decisions'] == len(live) == len(summary['percepts'])
    assert all(1 <= p['whisks_used'] <= 10 for p in summary['percepts'])

    # An independent reader (rosbags) reads every message of the recorded bag.
    typestore = project_typestore()
    counts: dict[str, int] = {}
    with AnyReader([bag_dir], default_typestore=typestore) as reader:
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
        percepts = [
            reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(by_topic(reader, '/perception/percept'))
        ]
        cycles = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(by_topic(reader, '/whisk/cycle'))]
        cycle_ends = [c.index for c in cycles if c.event == 2]  # EVENT_CYCLE_END
        posterior_whisks = [
            reader.deserialize(raw, c.msgtype).whisk_index
            for c, _, raw in reader.messages(by_topic(reader, '/perception/posterior'))
        ]
    # The graph keeps whisking while the sweep node writes its summary and the launcher stops the
    # nodes, so the bag may hold a decision or two more than the summary: never fewer, and the
    # summary's decisions are the bag's first ones.
    assert counts['/perception/percept'] >= summary['decisions']
    assert [p.decision_index for p in percepts][: summary['decisions']] == [
        p['decision_index'] for p in summary['percepts']
    ]
    # The 100 s sweep at 1 kHz in batches of 10 samples (the recorder joins a few simulated
    # seconds after the simulator starts at twice real time), and a posterior for every whisk that
    # ended while the decision node ran: it subscribes after the recorder and is stopped with it,
    # so how many whisks it misses at the bag's ends depends on how fast the processes start.
    assert counts['/whiskers/deflection'] >= 9_000
    assert len(cycle_ends) >= 170 and len(posterior_whisks) >= 150
    first, last = posterior_whisks[0], posterior_whisks[-1]
    assert posterior_whisks == [i for i in cycle_ends if first <= i <= last]
    assert counts['/clock'] >= counts['/whiskers/deflection'] - 10
    assert sum(p.is_null for p in percepts[: summary['decisions']]) == summary['null_decisions']
    # The simulated robot is the realistic one; its session's draws are in the bag and its metadata.
    draws = json.loads(open_bag(bag_dir).metadata.custom_data['variability'])
    assert (draws['profile'], draws['robot_seed'], draws['session_seed']) == ('realistic', 0, 900)
    assert counts['/sim/variability'] == 1

    # What the demo's video is rendered from: the joint states, at the sim node's 100 Hz, and the
    # head pose; a second of it rendered rebuilds this session's robot from the bag.
    assert counts['/whiskers/joint_states'] >= 9_000 and counts['/arm/pose'] >= 9_000
    from whisker_bringup import bag_video
    from whisker_sim import rendering

    scene = bag_video.bag_scene(bag_dir)
    assert (scene.rig, scene.object_name, scene.variability['session_seed']) == ('g1', 'hemicylinder_50', 900)
    if rendering.gl_available()[0]:
        video = bag_video.render_bag(bag_dir, start_s=50.0, duration_s=1.0, fps=10.0, width=160, height=90, stills=1)
        assert video.frames == 11 and video.video == tmp_path / 'demo_bag.mp4' and video.stills
