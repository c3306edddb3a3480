"""Topic-level tests of the simulated robot's variability: sim/variability, sim/reset sessions,
the recorder's bag metadata, and bad variability parameters.

The published draws are compared with those of a ROS-free ``WhiskerSimulator`` built from the
same parameters: what the topic and the bag carry is enough to regenerate the session.
"""

from __future__ import annotations

import json
import math
import signal

import pytest
import yaml
from ros_harness import wait_until

from whisker_common.qos import LATCHED
from whisker_interfaces.msg import SessionVariability
from whisker_interfaces.srv import Reset, SetScene, Step
from whisker_sim.simulator import WhiskerSimulator
from whisker_sim.variability import default_variability_path

ROBOT_SEED, SESSION_SEED, NEXT_SESSION = 5, 9, 10
# Paused: the tests need no samples, and nothing competes with DDS discovery for the cores.
SIM_PARAMS = {'robot_seed': ROBOT_SEED, 'session_seed': SESSION_SEED, 'start_paused': True}


def expected_draws(session_seed: int, **scene) -> dict:
    """The draws of the default scene (G1, one row) on the realistic profile, computed here."""
    sim = WhiskerSimulator(variability='realistic', robot_seed=ROBOT_SEED, session_seed=session_seed, **scene)
    return sim.describe_variability()


def draws(msg: SessionVariability) -> dict:
    return json.loads(msg.draws_json)


def start_sim(graph, probe, **params):
    """Start the sim node (paused) and return it once its services answer (it is fully up)."""
    sim = graph.start('whisker_sim', 'sim', params={**SIM_PARAMS, **params})
    reply = probe.call(Step, 'sim/step', Step.Request(steps=2), timeout=90)
    assert reply.success, reply.message
    return sim


def sessions(probe) -> list[int]:
    return [m.session_seed for m in probe.messages('sim/variability')]


def test_sim_publishes_its_session_draws_latched_and_a_reset_starts_a_new_session(graph, probe):
    start_sim(graph, probe)
    # Subscribed only now, long after the node published at start: latched, so it still arrives.
    probe.subscribe('sim/variability', SessionVariability, LATCHED)
    first = probe.wait_for('sim/variability', count=1, graph=graph)[0]
    assert (first.profile, first.robot_seed, first.session_seed, first.rig) == (
        'realistic',
        ROBOT_SEED,
        SESSION_SEED,
        'g1',
    )  # realistic is the default
    assert (first.header.stamp.sec, first.header.stamp.nanosec) == (0, 0)
    assert draws(first) == expected_draws(SESSION_SEED)

    reply = probe.call(Reset, 'sim/reset', Reset.Request(seed=-1, session_seed=NEXT_SESSION))
    assert reply.success and f'session seed {NEXT_SESSION}' in reply.message, reply.message
    probe.wait_for('sim/variability', graph=graph, predicate=lambda m: NEXT_SESSION in sessions(probe))
    second = probe.messages('sim/variability')[-1]
    assert (second.robot_seed, second.session_seed) == (ROBOT_SEED, NEXT_SESSION)
    new, old = draws(second), draws(first)
    assert new == expected_draws(NEXT_SESSION)
    assert new['robot'] == old['robot']  # the same robot...
    assert new['session'] != old['session']  # ...in another session

    # A reset without a session seed keeps the session; a scene change republishes its draws.
    assert probe.call(Reset, 'sim/reset', Reset.Request(seed=3)).success
    probe.wait_for('sim/variability', count=3, graph=graph)
    assert draws(probe.messages('sim/variability')[-1]) == {**new, 'noise_seed': 3}
    assert probe.call(SetScene, 'sim/set_scene', SetScene.Request(rows=2)).success
    probe.wait_for('sim/variability', count=4, graph=graph)
    assert draws(probe.messages('sim/variability')[-1]) == {**expected_draws(NEXT_SESSION, rows=2), 'noise_seed': 3}
    refused = probe.call(Reset, 'sim/reset', Reset.Request(seed=-1, session_seed=2**32))
    assert not refused.success and 'session_seed must be <= 4294967295' in refused.message


def messages_in_file(path, topic: str) -> int:
    """Messages of ``topic`` an MCAP file being written holds so far (its flushed chunks)."""
    from whisker_bringup.bag import scan_mcap

    if not path.exists():
        return 0
    scan = scan_mcap(path)
    return sum(scan.counts.get(cid, 0) for cid, ch in scan.channels.items() if ch.topic == topic)


def _acknowledged(recorder, session_seed: int) -> bool:
    return (
        f"custom_data variability: profile 'realistic', rig 'g1', robot seed {ROBOT_SEED}, "
        f'session seed {session_seed}' in recorder.output()
    )


def test_recorded_bag_carries_the_draws_in_its_metadata(graph, probe, tmp_path):
    from ros_harness import project_typestore
    from rosbags.highlevel import AnyReader

    from whisker_bringup.bag import open_bag
    from whisker_bringup.bag.reindex import reindex

    probe.subscribe('sim/variability', SessionVariability, LATCHED)
    start_sim(graph, probe)
    # Both recorders start after the simulator: the latched topic reaches them all the same.
    everything = graph.start('whisker_bringup', 'recorder', name='rec_all', params={'output': str(tmp_path / 'all')})
    deflection_only = graph.start(
        'whisker_bringup',
        'recorder',
        name='rec_deflection',
        params={'output': str(tmp_path / 'deflection'), 'topics': ['whiskers/deflection'], 'flush_period_s': 0.1},
    )
    for rec in (everything, deflection_only):
        assert wait_until(lambda rec=rec: _acknowledged(rec, SESSION_SEED) or not rec.alive(), timeout=60), rec.output()
    # The all-topics recorder must have written the first session's message before the reset
    # (depth 1: a later match would only get the second): wait until it is in the file.
    assert wait_until(
        lambda: messages_in_file(tmp_path / 'all' / 'all_0.mcap', '/sim/variability') == 1, timeout=60, poll=0.1
    ), everything.output()
    assert probe.call(Reset, 'sim/reset', Reset.Request(seed=-1, session_seed=NEXT_SESSION)).success
    for rec in (everything, deflection_only):
        assert wait_until(lambda rec=rec: _acknowledged(rec, NEXT_SESSION) or not rec.alive(), timeout=60), rec.output()
    published = probe.wait_for('sim/variability', graph=graph, predicate=lambda m: NEXT_SESSION in sessions(probe))
    latest = published[-1].draws_json
    # The recorded topic comes through the recorder's own (raw) subscription: wait until its
    # second message is written too before stopping the recorder.
    assert wait_until(
        lambda: messages_in_file(tmp_path / 'all' / 'all_0.mcap', '/sim/variability') == 2, timeout=60, poll=0.1
    ), everything.output()

    # A clean close: metadata.yaml's custom_data holds the latest draws, exactly as published.
    assert everything.stop() == 0, everything.output()
    meta = yaml.safe_load((tmp_path / 'all' / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['custom_data']['variability'] == latest
    assert json.loads(meta['custom_data']['variability']) == expected_draws(NEXT_SESSION)
    # Every topic recorded: the topic is in the bag, both sessions, read by an independent reader.
    with AnyReader([tmp_path / 'all'], default_typestore=project_typestore()) as reader:
        connections = [c for c in reader.connections if c.topic == '/sim/variability']
        in_bag = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections)]
    assert [m.session_seed for m in in_bag] == [SESSION_SEED, NEXT_SESSION]
    assert in_bag[-1].draws_json == latest
    # bag_reindex rebuilds metadata.yaml with the draws (from the MCAP rosbag2 record).
    (tmp_path / 'all' / 'metadata.yaml').unlink()
    assert reindex(tmp_path / 'all', log=lambda _: None).custom_data['variability'] == latest

    # A recorder of one topic, killed: reindex still recovers the draws it stored.
    deflection_only.send(signal.SIGKILL)
    deflection_only.process.wait(timeout=10)
    assert not (tmp_path / 'deflection' / 'metadata.yaml').exists()
    reindex(tmp_path / 'deflection', log=lambda _: None)
    bag = open_bag(tmp_path / 'deflection')
    assert bag.metadata.custom_data['variability'] == latest and '/sim/variability' not in bag.topics


def _variability_file(tmp_path, edit) -> str:
    """A copy of the package's variability.yaml with ``edit`` applied to its data (a string
    ``edit`` is the file's whole text instead)."""
    path = tmp_path / 'variability.yaml'
    if isinstance(edit, str):
        path.write_text(edit)
        return str(path)
    data = yaml.safe_load(default_variability_path().read_text())
    edit(data)
    path.write_text(yaml.safe_dump(data))
    return str(path)


HALL_GAIN = 'profiles.realistic.robot.hall_gain'


def _set_hall_gain(value):
    def edit(data):
        data['profiles']['realistic']['robot']['hall_gain']['value'] = value

    return edit


def _drop_trial_section(data):
    del data['profiles']['realistic']['trial']


@pytest.mark.parametrize(
    ('params', 'expected'),
    [
        (
            {'variability_profile': 'bogus'},
            "sim parameter variability_profile must be one of ['ideal', 'realistic'] (profiles of the package's "
            "variability.yaml), got 'bogus'",
        ),
        ({'robot_seed': -1}, "parameter 'robot_seed' = -1 is not allowed: must be an integer in [0, 4294967295]"),
        (
            {'session_seed': 2**32},
            "parameter 'session_seed' = 4294967296 is not allowed: must be an integer in [0, 4294967295]",
        ),
        ({'variability_file': 'NEGATIVE'}, f'{HALL_GAIN}: must be a finite number 0 .. 0.2 (relative), got -0.05'),
        ({'variability_file': 'NAN'}, f'{HALL_GAIN}: must be a finite number 0 .. 0.2 (relative), got nan'),
        ({'variability_file': 'NO_TRIAL'}, 'profiles.realistic.trial: missing section'),
        ({'variability_file': 'NOT_YAML'}, 'not valid YAML: while parsing a flow node | expected the node content'),
    ],
    ids=[
        'unknown-profile',
        'negative-robot-seed',
        'session-seed-too-large',
        'negative-magnitude',
        'nan-magnitude',
        'missing-section',
        'not-yaml',
    ],
)
def test_bad_variability_parameters_stop_the_node_with_one_line(graph, tmp_path, params, expected):
    files = {
        'NEGATIVE': _set_hall_gain(-0.05),
        'NAN': _set_hall_gain(math.nan),
        'NO_TRIAL': _drop_trial_section,
        'NOT_YAML': 'profiles:\n  realistic: [1,\n',
    }
    if params.get('variability_file') in files:
        path = _variability_file(tmp_path, files[params['variability_file']])
        params = {**params, 'variability_file': path}
        expected = f'sim parameter variability_file: {path}: {expected}'
    sim = graph.start('whisker_sim', 'sim', params=params)
    sim.process.wait(timeout=60)
    out = sim.output()
    assert sim.process.returncode == 2, out
    assert 'Traceback' not in out, out
    lines = [line for line in out.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith('[sim] error: ') and expected in lines[0], out
