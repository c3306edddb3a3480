"""Topic-level tests of the sim node's services: set_scene, reset, set_pause, step."""

from __future__ import annotations

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from ros_harness import wait_until
from rosgraph_msgs.msg import Clock

from whisker_common.qos import CLOCK, COMMAND
from whisker_common.stamps import time_ns
from whisker_interfaces.msg import GroundTruth, WhiskerDeflection
from whisker_interfaces.srv import Reset, SetPause, SetScene, Step

MS = 1_000_000
#: [s] The sim's /diagnostics period here: its reports say whether it is paused and at which time.
DIAGNOSTICS_PERIOD = 0.1


def last_sample(probe):
    msgs = probe.messages('whiskers/deflection')
    return msgs[-1].first_sample_index + msgs[-1].num_samples if msgs else 0


def physics_reports(probe):
    """The sim's physics reports received since the last clear, as (paused, sim time [ns])."""
    reports = []
    for array in probe.messages('/diagnostics'):
        for status in array.status:
            if status.name == 'sim: physics':
                values = {kv.key: kv.value for kv in status.values}
                reports.append((values['paused'] == 'True', round(float(values['sim_time_s']) * 1000) * MS))
    return reports


def wait_for_physics(probe, graph, wanted, *, count=1):
    """Wait until ``count`` physics reports are ``wanted``; return them."""

    def matching():
        return [r for r in physics_reports(probe) if wanted(r)]

    probe.wait_for('/diagnostics', graph=graph, predicate=lambda _: len(matching()) >= count)
    return matching()


def _from_first(msgs, is_new):
    """The messages from the first one for which ``is_new`` holds on (none: empty)."""
    first = next((i for i, m in enumerate(msgs) if is_new(m)), len(msgs))
    return msgs[first:]


def test_set_scene_switches_object_and_rig_without_restart(graph, probe):
    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    probe.subscribe('sim/ground_truth', GroundTruth)
    sim = graph.start('whisker_sim', 'sim', params={'real_time_factor': 0.0})
    probe.wait_for('sim/ground_truth', count=5, graph=graph, timeout=120)
    assert probe.messages('sim/ground_truth')[-1].object_name == 'hemicylinder_50'
    pid = sim.pid

    reply = probe.call(SetScene, 'sim/set_scene', SetScene.Request(object_name='hemicylinder_80'))
    assert reply.success, reply.message

    # Messages of the old scene may still be on their way (an unthrottled sim publishes far
    # faster than the probe takes them): wait for the new scene's, then nothing old follows.
    def is_new(t):
        return t.object_name == 'hemicylinder_80'

    truth = probe.wait_for('sim/ground_truth', graph=graph, predicate=lambda m: len(_from_first(m, is_new)) >= 5)
    new = _from_first(truth, is_new)
    assert {m.object_name for m in new} == {'hemicylinder_80'}
    assert new[-1].object_diameter == pytest.approx(0.08) and new[-1].object_index == 5

    bad = probe.call(SetScene, 'sim/set_scene', SetScene.Request(object_name='teapot'))
    assert not bad.success and 'teapot' in bad.message

    reply = probe.call(SetScene, 'sim/set_scene', SetScene.Request(rig='stage'))
    assert reply.success, reply.message

    def is_stage(d):
        return d.whisker_names == ['w0']

    msgs = probe.wait_for('whiskers/deflection', graph=graph, predicate=lambda m: len(_from_first(m, is_stage)) >= 5)
    stage = _from_first(msgs, is_stage)
    assert all(d.whisker_names == ['w0'] and d.header.frame_id == 'table' for d in stage)
    assert stage[0].first_sample_index == 0  # the simulation restarted at t = 0
    truth = probe.wait_for(
        'sim/ground_truth', graph=graph, predicate=lambda m: len(_from_first(m, lambda t: t.rig == 'stage')) >= 2
    )
    assert truth[-1].rig == 'stage' and truth[-1].object_name == 'pole'
    assert sim.alive() and sim.pid == pid


def test_pause_step_resume_and_reset(graph, probe):
    subscriptions = [
        probe.subscribe('whiskers/deflection', WhiskerDeflection),
        probe.subscribe('/clock', Clock, CLOCK),
        probe.subscribe('/diagnostics', DiagnosticArray, COMMAND),
    ]
    sim = graph.start(
        'whisker_sim',
        'sim',
        params={'real_time_factor': 1.0, 'start_paused': True, 'diagnostics_period': DIAGNOSTICS_PERIOD},
    )

    # The probe's subscriptions have matched the simulator's publishers before anything is published
    # (a message sent to a subscription that has not yet matched arrives only seconds later).
    def matched():
        assert sim.alive(), graph.logs()
        return all(sub.get_publisher_count() >= 1 for sub in subscriptions)

    assert wait_until(matched, timeout=60), graph.logs()
    # Paused from the start: the services answer, nothing is published.
    reply = probe.call(Step, 'sim/step', Step.Request(steps=10), timeout=60)
    assert reply.success, reply.message
    assert time_ns(reply.sim_time) == 5 * MS  # 10 physics steps of 0.5 ms = 5 samples
    msgs = probe.wait_for('whiskers/deflection', count=1, graph=graph)
    assert [(m.first_sample_index, m.num_samples) for m in msgs] == [(0, 5)]
    reply = probe.call(Step, 'sim/step', Step.Request(steps=25))  # rounded up to whole samples: 13
    assert time_ns(reply.sim_time) == 18 * MS and '13 sample(s)' in reply.message
    msgs = probe.wait_for('whiskers/deflection', count=3, graph=graph)
    assert [(m.first_sample_index, m.num_samples) for m in msgs] == [(0, 5), (5, 10), (15, 3)]
    probe.wait_for('/clock', graph=graph, predicate=lambda m: bool(m) and time_ns(m[-1].clock) == 18 * MS)
    # Still paused: two reports, a diagnostics period apart, at 18 ms, and no message beyond.
    wait_for_physics(probe, graph, lambda r: r == (True, 18 * MS), count=2)
    assert len(probe.messages('whiskers/deflection')) == 3

    reply = probe.call(SetPause, 'sim/set_pause', SetPause.Request(pause=False))
    assert reply.success and not reply.paused
    msgs = probe.wait_for('whiskers/deflection', count=50, graph=graph)
    # Resumed where it stopped: continuous sample indices.
    assert [m.first_sample_index for m in msgs[2:6]] == [15, 18, 28, 38]
    refused = probe.call(Step, 'sim/step', Step.Request(steps=1))
    assert not refused.success and 'paused' in refused.message

    reply = probe.call(SetPause, 'sim/set_pause', SetPause.Request(pause=True))
    assert reply.success and reply.paused
    # Paused at the time its reports give (it published everything up to then before answering):
    # every message up to then arrives, and no more while two reports a period apart say so.
    probe.clear('/diagnostics')
    paused_at = wait_for_physics(probe, graph, lambda r: r[0])[0][1]
    probe.wait_for('whiskers/deflection', graph=graph, predicate=lambda _: last_sample(probe) * MS >= paused_at)
    count = len(probe.messages('whiskers/deflection'))
    wait_for_physics(probe, graph, lambda r: r == (True, paused_at), count=2)
    assert len(probe.messages('whiskers/deflection')) == count and last_sample(probe) * MS == paused_at

    reply = probe.call(Reset, 'sim/reset', Reset.Request(seed=7))
    assert reply.success, reply.message
    probe.clear()
    probe.call(Step, 'sim/step', Step.Request(steps=2))
    msgs = probe.wait_for('whiskers/deflection', count=1, graph=graph)
    assert (msgs[0].first_sample_index, time_ns(msgs[0].header.stamp)) == (0, 1 * MS)
    assert sim.alive()
