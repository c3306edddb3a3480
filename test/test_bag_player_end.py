"""The player's end and its /clock guard, with a real player process and a real subscriber.

* At rate 0 (as fast as possible) with ``exit_when_done``, every reliable message reaches a
  subscriber before the player exits: it waits for the acknowledgements instead of exiting
  with messages still queued.
* A /clock publisher that appears only after the player's start-up check (slow discovery, or
  a simulator started during replay) stops the player with exit code 2 and the reason.
"""

from __future__ import annotations

from pathlib import Path

from rclpy.serialization import serialize_message
from ros_harness import wait_until
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from whisker_bringup.bag import BagWriter
from whisker_bringup.bag.qos import make_qos
from whisker_common.qos import CLOCK, SENSOR_STREAM
from whisker_interfaces.msg import WhiskerDeflection

T0 = 1_700_000_000_000_000_000
COUNT = 3000
RELIABLE = [make_qos(depth=5000, reliability='reliable')]


def write_stream_bag(path: Path, count: int = COUNT) -> None:
    """``count`` deflection messages and as many /clock ticks, 1 ms apart, offered reliable."""
    writer = BagWriter(path)
    deflection = writer.add_topic(
        '/whiskers/deflection', 'whisker_interfaces/msg/WhiskerDeflection', offered_qos_profiles=RELIABLE
    )
    clock = writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock', offered_qos_profiles=RELIABLE)
    msg = WhiskerDeflection(whisker_names=['r0w0'], sample_period=0.001, num_samples=1, hall_x=[0.0], hall_y=[0.0])
    tick = Clock()
    for i in range(count):
        stamp = T0 + i * 1_000_000
        msg.first_sample_index = i
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        tick.clock = msg.header.stamp
        writer.write(deflection, stamp, serialize_message(msg))
        writer.write(clock, stamp, serialize_message(tick))
    writer.close()


def test_rate_0_exit_when_done_delivers_every_reliable_message(graph, probe, tmp_path):
    bag = tmp_path / 'stream'
    write_stream_bag(bag)
    probe.subscribe('/whiskers/deflection', WhiskerDeflection, SENSOR_STREAM)
    probe.subscribe('/clock', Clock, CLOCK)
    player = graph.start(
        'whisker_bringup',
        'player',
        args=[str(bag)],
        params={'rate': 0.0, 'exit_when_done': True, 'start_paused': True, 'clock_check_s': 0.0},
    )
    # Resume once the player's publishers have matched the probe's subscriptions.
    assert wait_until(
        lambda: probe.node.count_publishers('/whiskers/deflection') >= 1 and probe.node.count_publishers('/clock') >= 1,
        timeout=60,
    ), player.output()
    assert probe.call(Trigger, '/player/resume', Trigger.Request()).success
    assert player.process.wait(timeout=120) == 0, player.output()
    assert f'played {2 * COUNT} messages' in player.output(), player.output()
    assert 'not acknowledged' not in player.output(), player.output()
    # Acknowledged means in the probe's reader queue: its callbacks may still be taking them.
    got = [m.first_sample_index for m in probe.wait_for('/whiskers/deflection', count=COUNT, timeout=30)]
    clocks = probe.wait_for('/clock', count=COUNT, timeout=30)
    assert got == list(range(COUNT)), (len(got), got[:3], got[-3:])
    assert len(clocks) == COUNT
    assert 'Failed to publish log message' not in player.output(), player.output()


def test_a_clock_publisher_appearing_during_replay_stops_the_player(graph, probe, tmp_path):
    bag = tmp_path / 'stream'
    write_stream_bag(bag, count=200)
    player = graph.start(
        'whisker_bringup', 'player', args=[str(bag)], params={'rate': 0.01, 'clock_check_s': 0.0, 'publish_clock': True}
    )
    assert wait_until(lambda: 'playing ' in player.output(), timeout=60), player.output()
    probe.publisher(Clock, '/clock', CLOCK)  # e.g. a simulator started during the replay
    assert player.process.wait(timeout=60) == 2, player.output()
    out = player.output()
    assert 'another node publishes /clock (' in out and 'during replay' in out and 'Traceback' not in out, out
