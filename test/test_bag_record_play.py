"""Recorder and player as real node processes on real DDS topics.

The stream publisher is this file run as a script (``python test_bag_record_play.py --count N``):
it publishes ``whiskers/deflection`` with a gap-free ``first_sample_index`` (and, with
``--sim-clock``, ``/clock`` after every sample, as the simulator does) once the recorder's
subscriptions have matched, plus one latched ``config`` string, and stays (so that reliable
delivery can complete) until its standard input is closed: the tests close it once the
recorder's ``/diagnostics`` report every message written.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from ros_harness import diagnostics_report, wait_until
from rosbags.interfaces import QosDurability

HERE = Path(__file__).resolve()
TOPIC = '/whiskers/deflection'
#: [s] The recorders' /diagnostics period here: their reports count the messages written.
DIAGNOSTICS_PERIOD = 0.1


# --------------------------------------------------------------------------- publisher process


def publish_stream(
    count: int, rate: float, sim_clock: bool, first: int = 0, *, config_subscribers: int = 0, clock_subscribers: int = 0
) -> None:
    import rclpy
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    from whisker_common.qos import CLOCK, LATCHED, SENSOR_STREAM
    from whisker_interfaces.msg import WhiskerDeflection

    rclpy.init()
    node = Node('stream_publisher')
    pub = node.create_publisher(WhiskerDeflection, 'whiskers/deflection', SENSOR_STREAM)
    latched = node.create_publisher(String, 'config', LATCHED)
    clock_pub = node.create_publisher(Clock, '/clock', CLOCK) if sim_clock else None
    latched.publish(String(data='{"rig": "g1"}'))
    # The recorder subscribes to each topic once it has discovered it: wait for all it records.
    wanted = [(pub, 1), (latched, config_subscribers)] + ([(clock_pub, clock_subscribers)] if sim_clock else [])
    deadline = time.monotonic() + 60.0
    while any(p.get_subscription_count() < n for p, n in wanted) and time.monotonic() < deadline:
        time.sleep(0.01)
    start = time.monotonic()
    names = ['r0w0', 'r0w1', 'r0w2', 'r0w3']
    msg = WhiskerDeflection(whisker_names=names, sample_period=0.001, num_samples=1)
    clock = Clock()
    for i in range(first, first + count):
        msg.first_sample_index = i
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(i * 1_000_000, 1_000_000_000)
        msg.hall_x = [0.001 * (i % 1000), 0.1, 0.2, 0.3]
        msg.hall_y = [-0.001 * (i % 1000), 0.0, 0.0, 0.0]
        pub.publish(msg)
        if clock_pub is not None:
            clock.clock = msg.header.stamp
            clock_pub.publish(clock)
        wait = start + (i - first + 1) / rate - time.monotonic()
        if wait > 0:
            time.sleep(wait)
    print(f'published {count} in {time.monotonic() - start:.3f} s', flush=True)
    sys.stdin.read()  # the writers stay until the test has seen every message recorded
    node.destroy_node()
    rclpy.try_shutdown()


def start_publisher(
    tmp_path: Path,
    count: int,
    rate: float,
    *,
    sim_clock: bool = False,
    config_subscribers: int = 0,
    clock_subscribers: int = 0,
) -> subprocess.Popen:
    """The stream publisher; it starts once the recorder has ``config_subscribers`` subscriptions
    to ``config`` and (``sim_clock``) ``clock_subscribers`` to ``/clock``, besides the stream's."""
    log = (tmp_path / f'publisher_{count}_{rate}.log').open('wb')
    return subprocess.Popen(
        [
            sys.executable,
            str(HERE),
            '--count',
            str(count),
            '--rate',
            str(rate),
            '--config-subscribers',
            str(config_subscribers),
            '--clock-subscribers',
            str(clock_subscribers),
            *(['--sim-clock'] if sim_clock else []),
        ],
        stdin=subprocess.PIPE,
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def finish(proc: subprocess.Popen, timeout: float = 120.0, *, kill: bool = False) -> None:
    """Let the publisher end (it has published everything once it reads the end of its input);
    ``kill``: end it now (nobody is left to receive the rest)."""
    try:
        if kill:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.stdin.close()
        proc.wait(timeout=timeout)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


# --------------------------------------------------------------------------- helpers


def indices(bag_dir: Path) -> list[int]:
    from rclpy.serialization import deserialize_message

    from whisker_bringup.bag import read_all
    from whisker_interfaces.msg import WhiskerDeflection

    msgs = read_all(bag_dir, [TOPIC])
    return [deserialize_message(m.data, WhiskerDeflection).first_sample_index for m in msgs]


def record(graph, path: Path, topics: list[str], **params):
    return graph.start(
        'whisker_bringup',
        'recorder',
        name=f'recorder_{path.name}',
        params={'output': str(path), 'topics': topics, 'diagnostics_period': DIAGNOSTICS_PERIOD, **params},
    )


def watch_diagnostics(probe) -> None:
    from diagnostic_msgs.msg import DiagnosticArray

    from whisker_common.qos import COMMAND

    probe.subscribe('/diagnostics', DiagnosticArray, COMMAND)


def written(probe, rec) -> int:
    """Messages the recorder ``rec`` last reported written (-1 before its first report)."""
    return int(diagnostics_report(probe, rec, 'recorder: bag').get('messages_written', -1))


def wait_running(probe, graph, rec) -> None:
    """Wait for the first report of the recorder ``rec``: it has been made and spins."""

    def reported() -> bool:
        assert rec.alive(), graph.logs()
        return written(probe, rec) >= 0

    assert wait_until(reported, timeout=60), f'{rec.name} never reported\n{graph.logs()}'


def wait_written(probe, graph, rec, count: int, timeout: float = 60.0) -> None:
    """Wait until the recorder ``rec`` reports ``count`` messages written, and no more."""

    def done() -> bool:
        assert rec.alive(), graph.logs()
        return written(probe, rec) >= count

    assert wait_until(done, timeout=timeout), f'{rec.name} wrote {written(probe, rec)} of {count}\n{graph.logs()}'
    assert written(probe, rec) == count


def stop(node) -> int:
    code = node.stop()
    assert code == 0, node.log_path.read_text(errors='replace')
    return code


# --------------------------------------------------------------------------- tests


def test_record_play_record_is_byte_identical(graph, probe, tmp_path):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    from rosgraph_msgs.msg import Clock

    from whisker_bringup.bag import open_bag, read_all
    from whisker_common.qos import CLOCK
    from whisker_common.stamps import time_ns

    a, b = tmp_path / 'a', tmp_path / 'b'
    watch_diagnostics(probe)
    probe.subscribe('/clock', Clock, CLOCK)  # counts the player's /clock messages
    rec_a = record(graph, a, ['whiskers/deflection', 'config'], custom_data='{"seed": "3"}')
    publisher = start_publisher(tmp_path, 600, 300.0, config_subscribers=1)
    wait_written(probe, graph, rec_a, 601)
    finish(publisher)
    stop(rec_a)
    bag_a = open_bag(a)
    assert bag_a.metadata.custom_data == {'seed': '3'}
    assert bag_a.topics[TOPIC].message_count == 600 and bag_a.topics['/config'].message_count == 1
    assert indices(a) == list(range(600))
    assert bag_a.topics['/config'].offered_qos_profiles[0].durability == QosDurability.TRANSIENT_LOCAL

    rec_b = record(graph, b, ['whiskers/deflection', 'config', '/clock'], use_sim_time=True)
    player = graph.start('whisker_bringup', 'player', args=[str(a)], params={'delay_s': 3.0})
    assert player.process.wait(timeout=60) == 0, player.output()
    # The player's last /clock is its last message's log time and it exited once every subscriber
    # had acknowledged everything: with that /clock here the probe has them all, and the recorder
    # has written every message once it reports 601 plus as many /clock messages.
    last = max(m.log_time for m in read_all(a))
    probe.wait_for('/clock', graph=graph, predicate=lambda m: bool(m) and time_ns(m[-1].clock) == last)
    wait_written(probe, graph, rec_b, 601 + len(probe.messages('/clock')))
    stop(rec_b)

    msgs_a, msgs_b = read_all(a), read_all(b, [TOPIC, '/config'])
    assert [m.topic for m in msgs_b].count(TOPIC) == 600
    by_topic = {
        t: ([m for m in msgs_a if m.topic == t], [m for m in msgs_b if m.topic == t]) for t in (TOPIC, '/config')
    }
    for topic, (ma, mb) in by_topic.items():
        assert [m.data for m in mb] == [m.data for m in ma], topic  # byte-identical payloads, same order
    # B logs in the replayed time (the player's /clock from A's timeline): the same stamps within the
    # delivery latency of /clock versus the message.
    lags = [mb.log_time - ma.log_time for ma, mb in zip(*by_topic[TOPIC], strict=True)]
    assert max(abs(x) for x in lags) < 500_000_000, (min(lags), max(lags))
    assert sorted(lags)[len(lags) // 2] < 50_000_000
    assert open_bag(b).topics['/config'].offered_qos_profiles[0].durability == QosDurability.TRANSIENT_LOCAL
    clocks = read_all(b, ['/clock'])
    assert len(clocks) >= 600 and clocks[0].log_time >= msgs_a[0].log_time - 20_000_000

    # Independent readers read every message of the re-recorded bag.
    total = open_bag(b).metadata.message_count
    with AnyReader([b]) as reader:
        assert sum(1 for _ in reader.messages()) == total
    with (b / 'b_0.mcap').open('rb') as stream:
        assert sum(1 for _ in make_reader(stream).iter_messages()) == total


def test_sigterm_closes_cleanly_and_sigkill_leaves_a_recoverable_bag(graph, probe, tmp_path):
    from whisker_bringup.bag import open_bag
    from whisker_bringup.bag.reindex import reindex

    watch_diagnostics(probe)
    term = record(graph, tmp_path / 'term', ['whiskers/deflection'])
    publisher = start_publisher(tmp_path, 300, 300.0)
    wait_written(probe, graph, term, 300)
    finish(publisher)
    term.send(signal.SIGTERM)
    assert term.process.wait(timeout=20) == 0, term.output()
    assert open_bag(tmp_path / 'term').metadata.message_count == 300

    killed = record(graph, tmp_path / 'kill', ['whiskers/deflection'], flush_period_s=0.2)
    publisher = start_publisher(tmp_path, 3000, 1000.0)
    deadline = time.monotonic() + 60
    mcap_file = tmp_path / 'kill' / 'kill_0.mcap'
    while not mcap_file.exists() or mcap_file.stat().st_size < 30_000:
        assert time.monotonic() < deadline, killed.output()
        time.sleep(0.05)
    killed.send(signal.SIGKILL)
    killed.process.wait(timeout=10)
    finish(publisher, kill=True)
    assert not (tmp_path / 'kill' / 'metadata.yaml').exists()
    meta = reindex(tmp_path / 'kill', log=lambda _: None)
    got = indices(tmp_path / 'kill')
    assert 0 < len(got) < 3000 and got == list(range(len(got)))  # a gap-free prefix
    assert meta.message_count == len(got)

    again = graph.start('whisker_bringup', 'recorder', name='again', args=[str(tmp_path / 'kill')])
    assert again.process.wait(timeout=20) == 2
    assert f'{tmp_path / "kill"} already exists' in again.output()


def test_recorder_pause_resume_and_discovery(graph, probe, tmp_path):
    from rclpy.duration import Duration
    from std_srvs.srv import Trigger

    from whisker_common.qos import SENSOR_STREAM
    from whisker_interfaces.msg import WhiskerDeflection

    watch_diagnostics(probe)
    rec = graph.start(
        'whisker_bringup',
        'recorder',
        params={'output': str(tmp_path / 'p'), 'regex': '^/whiskers/', 'diagnostics_period': DIAGNOSTICS_PERIOD},
    )
    wait_running(probe, graph, rec)  # the topic appears only once the recorder runs: discovered while recording
    pub = probe.publisher(WhiskerDeflection, 'whiskers/deflection', SENSOR_STREAM)
    assert wait_until(lambda: pub.get_subscription_count() >= 1, timeout=30), rec.output()

    def burst(first: int) -> None:
        for i in range(first, first + 100):
            pub.publish(WhiskerDeflection(first_sample_index=i, num_samples=1))

    burst(0)
    wait_written(probe, graph, rec, 100)
    assert probe.call(Trigger, '/recorder/pause', Trigger.Request()).success
    assert not probe.call(Trigger, '/recorder/pause', Trigger.Request()).success
    burst(100)
    # Paused, the recorder takes these and writes nothing (no effect to wait for): wait until it
    # has them all, then until it has taken them all.
    assert pub.wait_for_all_acked(Duration(seconds=20)), rec.output()
    probe.wait_until_taken('recorder', 100)
    assert probe.call(Trigger, '/recorder/resume', Trigger.Request()).success
    burst(200)
    wait_written(probe, graph, rec, 200)
    stop(rec)
    assert indices(tmp_path / 'p') == [*range(100), *range(200, 300)]


def test_1khz_stream_in_sim_time_loses_nothing(graph, probe, tmp_path):
    """10 s of a 1 kHz deflection stream plus /clock, recorded in sim time: every sample, no gaps."""
    from whisker_bringup.bag import open_bag, read_all

    n = 10_000
    watch_diagnostics(probe)
    rec = record(graph, tmp_path / 'k', ['whiskers/deflection', '/clock'], use_sim_time=True)
    # /clock: the recorder's subscription that records it and its sim-time clock's.
    publisher = start_publisher(tmp_path, n, 1000.0, sim_clock=True, clock_subscribers=2)
    wait_written(probe, graph, rec, 2 * n, timeout=120)
    finish(publisher)
    stop(rec)
    assert indices(tmp_path / 'k') == list(range(n))
    meta = open_bag(tmp_path / 'k').metadata
    assert meta.topic('/clock').message_count == n
    logs = [m.log_time for m in read_all(tmp_path / 'k', [TOPIC])]
    # Log times are sim times: within the stream's 10 s span (held messages get the first /clock).
    assert logs == sorted(logs) and 0 <= logs[0] and logs[-1] <= (n - 1) * 1_000_000
    assert logs[-1] - logs[0] > 9_000_000_000


def test_player_services_offset_and_refusals(graph, probe, tmp_path):
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_srvs.srv import Trigger

    from whisker_bringup.bag import BagWriter
    from whisker_bringup.bag.qos import make_qos
    from whisker_common.qos import CLOCK
    from whisker_common.stamps import time_ns
    from whisker_interfaces.msg import WhiskerDeflection

    bag = tmp_path / 'small'
    t0 = 5_000_000_000
    with BagWriter(bag) as writer:
        topic = writer.add_topic(
            TOPIC,
            'whisker_interfaces/msg/WhiskerDeflection',
            offered_qos_profiles=[make_qos(depth=0, history='unknown')],
        )
        for i in range(20):
            data = serialize_message(WhiskerDeflection(first_sample_index=i))
            writer.write(topic, t0 + i * 50_000_000, data)

    probe.subscribe('whiskers/deflection', WhiskerDeflection)
    probe.subscribe('/clock', Clock, CLOCK)
    player = graph.start(
        'whisker_bringup',
        'player',
        args=[str(bag)],
        params={'start_paused': True, 'start_offset_s': 0.2, 'exit_when_done': False},
    )
    for _ in range(3):
        assert probe.call(Trigger, '/player/play_next', Trigger.Request()).success
    msgs = probe.wait_for('whiskers/deflection', count=3, timeout=30, graph=graph)
    # The /clock of the last stepped message (published before it) has arrived too.
    probe.wait_for('/clock', graph=graph, predicate=lambda m: bool(m) and time_ns(m[-1].clock) == t0 + 6 * 50_000_000)
    assert [m.first_sample_index for m in probe.messages('whiskers/deflection')] == [4, 5, 6]  # offset 0.2 s
    stamp = probe.messages('/clock')[-1].clock
    assert stamp.sec * 1_000_000_000 + stamp.nanosec == t0 + 6 * 50_000_000  # paused at the stepped message
    assert probe.call(Trigger, '/player/resume', Trigger.Request()).success
    probe.wait_for('whiskers/deflection', count=16, timeout=30, graph=graph)
    assert [m.first_sample_index for m in probe.messages('whiskers/deflection')] == list(range(4, 20))
    assert not probe.call(Trigger, '/player/play_next', Trigger.Request()).success  # not paused
    stop(player)
    assert msgs

    # Another /clock publisher (the simulator, say) is alive: the player refuses to start.
    probe.publisher(Clock, '/clock', CLOCK)
    refused = graph.start('whisker_bringup', 'player', name='refused', args=[str(bag)], params={'clock_check_s': 10.0})
    assert refused.process.wait(timeout=30) == 2
    assert 'another node publishes /clock (' in refused.output() and 'allow_other_clock' in refused.output()
    # Missing and truncated bags give an error naming the file.
    missing = graph.start(
        'whisker_bringup', 'player', name='missing', args=[str(tmp_path / 'none')], params={'allow_other_clock': True}
    )
    assert missing.process.wait(timeout=30) == 2 and f'{tmp_path / "none"}: no such bag' in missing.output()
    data = (bag / 'small_0.mcap').read_bytes()
    (bag / 'small_0.mcap').write_bytes(data[: len(data) // 2])
    torn = graph.start('whisker_bringup', 'player', name='torn', args=[str(bag)], params={'allow_other_clock': True})
    assert torn.process.wait(timeout=30) == 2 and 'small_0.mcap: truncated MCAP file' in torn.output()


@pytest.mark.slow
def test_60s_of_every_sim_topic_at_1khz_loses_nothing(graph, probe, tmp_path):
    """The simulator for 60 s of sim time, every topic recorded: no sample or message missing."""
    from rclpy.serialization import deserialize_message

    from whisker_bringup.bag import open_bag, read_all
    from whisker_interfaces.msg import WhiskerDeflection

    watch_diagnostics(probe)
    rec = graph.start('whisker_bringup', 'recorder', params={'output': str(tmp_path / 'soak'), 'use_sim_time': True})
    wait_running(probe, graph, rec)  # the recorder runs before the simulator's topics appear
    sim = graph.start('whisker_sim', 'sim', params={'real_time_factor': 1.0})
    bag_dir = tmp_path / 'soak'

    def simulated_s() -> float:
        assert sim.alive() and rec.alive(), graph.logs()
        return float(diagnostics_report(probe, sim, 'sim: physics').get('sim_time_s', 0.0))

    # About 65 s recorded: the simulator's reports give its time.
    assert wait_until(lambda: simulated_s() >= 66.0, timeout=180, poll=0.5), f'{simulated_s()} s simulated'
    stop(rec)  # whatever it had not taken yet is a gap-free tail of each topic left out
    sim.stop()
    bag = open_bag(bag_dir)
    samples = [deserialize_message(m.data, WhiskerDeflection) for m in read_all(bag_dir, [TOPIC])]
    assert samples, bag.metadata.topics
    expected = samples[0].first_sample_index
    for msg in samples:
        assert msg.first_sample_index == expected, 'deflection samples lost or duplicated'
        expected += msg.num_samples
    assert expected - samples[0].first_sample_index >= 60_000  # 60 s at 1 kHz
    # Other streams: their header stamps (set by the simulator) have no hole. Log times cannot
    # show this: a message queued behind a burst is logged later, in a cluster.
    from whisker_bringup.bag.rosqos import message_class

    checked = 0
    for topic in bag.metadata.topics:
        cls = message_class(topic.type)
        msgs = [deserialize_message(m.data, cls) for m in read_all(bag_dir, [topic.name])]
        # /diagnostics gathers the reports of several nodes (sim and recorder), each on its own period.
        if len(msgs) < 100 or not hasattr(msgs[0], 'header') or topic.name in (TOPIC, '/diagnostics'):
            continue
        stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in msgs]
        gaps = sorted(b - a for a, b in zip(stamps, stamps[1:]))
        median = gaps[len(gaps) // 2]
        assert gaps[0] > 0, f'{topic.name}: duplicated or reordered stamps'
        assert gaps[-1] < 2 * median, f'{topic.name}: a hole of {gaps[-1]} ns (period {median} ns)'
        checked += 1
    assert checked >= 2, [t.name for t in bag.metadata.topics]


if __name__ == '__main__':
    parser = argparse.ArgumentParser()
    parser.add_argument('--count', type=int, required=True)
    parser.add_argument('--rate', type=float, required=True)
    parser.add_argument('--sim-clock', action='store_true')
    parser.add_argument('--config-subscribers', type=int, default=0)
    parser.add_argument('--clock-subscribers', type=int, default=0)
    options = parser.parse_args()
    publish_stream(
        options.count,
        options.rate,
        options.sim_clock,
        config_subscribers=options.config_subscribers,
        clock_subscribers=options.clock_subscribers,
    )
