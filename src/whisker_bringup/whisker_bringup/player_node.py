"""``player``: replay a rosbag2 MCAP bag with its original types and QoS, and ``/clock``.

Publishes the recorded serialized messages as they are (no deserialization) on publishers
of the recorded types, with the QoS adapted from the recorded offers
(:func:`whisker_bringup.bag.rosqos.replay_qos`). Time follows the bag: ``/clock`` carries the
bag's log time at ``clock_rate_hz`` and before every message, so nodes run with
``use_sim_time:=true`` during replay. If the bag itself contains ``/clock`` and it is played,
those recorded messages are the clock and none is generated. Because a second clock would
make time jump, the player refuses to start while another node publishes ``/clock`` unless
``allow_other_clock:=true``: it looks for ``clock_check_s`` before the first message and keeps
looking during playback (discovery can take longer than any fixed wait), and stops with exit
code 2 when another ``/clock`` publisher turns up.

When the bag has been played (``exit_when_done``), the player waits until every subscriber has
acknowledged every reliable message (``ack_timeout_s`` at most) before it exits, so nothing
queued at the end is lost however fast it played.

Parameters: rate (0: as fast as possible), loop, topic filter (topics / regex / exclude_regex),
start_offset_s, start_paused, delay_s. Services (std_srvs/Trigger): ``~/pause``, ``~/resume``,
``~/play_next`` (while paused: publish the next message now).

Usage: ``ros2 run whisker_bringup player <bag_dir> --ros-args -p rate:=2.0 -p loop:=true``
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any

from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.duration import Duration
from rclpy.expand_topic_name import expand_topic_name
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from whisker_bringup.bag.metadata import BagError
from whisker_bringup.bag.reader import open_bag
from whisker_bringup.bag.rosqos import message_class, replay_qos
from whisker_bringup.bag.selection import TopicSelection
from whisker_common.node_parameters import declare_parameters
from whisker_common.qos import CLOCK
from whisker_common.runtime import EXIT_CONFIGURATION, EXIT_FAILURE, ConfigurationError, ManagedNode, run_node

PACKAGE = 'whisker_bringup'
CLOCK_TOPIC = '/clock'


class PlayerConfigError(ConfigurationError):
    """The player cannot start (the message says why and what to change)."""


class PlaybackClock:
    """Maps wall (monotonic) time to bag time at a rate; pausable. ROS-free and thread-safe."""

    def __init__(self, bag_time_ns: int, *, rate: float, paused: bool = False, monotonic: Any = time.monotonic) -> None:
        self._rate = rate
        self._now = monotonic
        self._lock = threading.Lock()
        self._anchor_bag = bag_time_ns
        self._anchor_wall = monotonic()
        self._paused = paused

    def reset(self, bag_time_ns: int) -> None:
        """Continue from ``bag_time_ns`` now."""
        with self._lock:
            self._anchor_bag = bag_time_ns
            self._anchor_wall = self._now()

    def now(self) -> int:
        """Current bag time (ns); frozen while paused; with rate <= 0 it stays at the anchor."""
        with self._lock:
            if self._paused or self._rate <= 0:
                return self._anchor_bag
            return self._anchor_bag + int((self._now() - self._anchor_wall) * self._rate * 1e9)

    def wall_until(self, bag_time_ns: int) -> float:
        """Seconds of wall time until the bag reaches ``bag_time_ns`` (inf while paused)."""
        with self._lock:
            if self._paused:
                return float('inf')
            if self._rate <= 0:
                return 0.0
            target = self._anchor_wall + (bag_time_ns - self._anchor_bag) / (self._rate * 1e9)
            return target - self._now()

    @property
    def paused(self) -> bool:
        return self._paused

    def set_paused(self, paused: bool) -> bool:
        """Pause or resume; returns False if it already was in that state."""
        current = self.now()
        with self._lock:
            if paused == self._paused:
                return False
            self._paused = paused
            self._anchor_bag = current
            self._anchor_wall = self._now()
            return True


def _node_names(endpoints: list) -> str:
    """The nodes of endpoints, as ``/ns/name`` (one whose name discovery has not brought yet: said so)."""
    return ', '.join(
        sorted(
            {
                'a node not yet named'
                if e.node_name.startswith('_NODE_')
                else f'{e.node_namespace.rstrip("/")}/{e.node_name}'
                for e in endpoints
            }
        )
    )


class Player(ManagedNode):
    """Plays one bag (see the module docstring); :meth:`run` is the playback loop."""

    def __init__(self, *, bag_path: str | None = None) -> None:
        super().__init__('player')
        p = declare_parameters(self, PACKAGE, 'player')
        path = bag_path or p['bag']
        if not path:
            raise PlayerConfigError('no bag given: pass the bag directory as the first argument or -p bag:=<dir>')
        try:
            self.bag = open_bag(path)
        except (BagError, FileNotFoundError, ValueError) as exc:
            raise PlayerConfigError(f'player: cannot play {path!r}: {exc}') from None
        names = [expand_topic_name(n, self.get_name(), self.get_namespace()) for n in p['topics'] if n]
        selects = TopicSelection.from_parameters(names, p['regex'], p['exclude_regex'], include_hidden=True)
        self.topics = [t for t in self.bag.metadata.topics if selects(t.name)]
        if not self.topics:
            raise PlayerConfigError(
                f'{self.bag.path}: no recorded topic matches {selects.describe()} '
                f'(recorded: {[t.name for t in self.bag.metadata.topics]})'
            )
        self._rate = float(p['rate'])
        self._loop = bool(p['loop'])
        self._offset_ns = int(float(p['start_offset_s']) * 1e9)
        self._delay = float(p['delay_s'])
        self._ack_timeout = float(p['ack_timeout_s'])
        self.exit_when_done = bool(p['exit_when_done'])
        bag_has_clock = any(t.name == CLOCK_TOPIC for t in self.topics)
        self._make_clock = bool(p['publish_clock']) and not bag_has_clock
        clock_rate = float(p['clock_rate_hz'])
        self._clock_period = 1.0 / clock_rate if clock_rate > 0 else float('inf')
        self._guard_clock = (self._make_clock or bag_has_clock) and not p['allow_other_clock']
        if self._guard_clock:
            self._refuse_other_clock(float(p['clock_check_s']))

        self._replay_pubs: dict[str, Any] = {}
        for topic in self.topics:
            qos = replay_qos(topic.offered_qos_profiles, depth=int(p['qos_depth']))
            try:
                msg_type = message_class(topic.type)
            except (ImportError, ValueError) as exc:
                raise PlayerConfigError(
                    f'player: cannot load the type {topic.type} of {topic.name}: {exc} '
                    '(exclude the topic with exclude_regex)'
                ) from None
            self._replay_pubs[topic.name] = self.create_publisher(msg_type, topic.name, qos)
        self._clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, CLOCK) if self._make_clock else None
        self._last_clock = -1
        self.start_ns = self.bag.metadata.starting_time_ns + self._offset_ns
        self.clock = PlaybackClock(self.start_ns, rate=self._rate, paused=bool(p['start_paused']))
        self._steps = 0
        self._wake = threading.Event()
        self._stop = threading.Event()
        self.done = threading.Event()
        self.published = 0
        self.create_service(Trigger, '~/pause', self._on_pause)
        self.create_service(Trigger, '~/resume', self._on_resume)
        self.create_service(Trigger, '~/play_next', self._on_play_next)
        if self._guard_clock:
            self.create_timer(0.5, self._watch_other_clock, clock=RclClock(clock_type=ClockType.STEADY_TIME))
        self._thread = threading.Thread(target=self.run, name='playback', daemon=True)
        self.get_logger().info(
            f'playing {self.bag.path} ({self.bag.metadata.message_count} messages, '
            f'{self.bag.metadata.duration_ns / 1e9:.3f} s): {[t.name for t in self.topics]} '
            f'at rate {self._rate}'
            f'{", looping" if self._loop else ""}{", paused" if self.clock.paused else ""}'
        )

    def _other_clock_publishers(self) -> list:
        """The /clock publishers of other nodes (this node's own publisher excluded)."""
        own = (self.get_name(), self.get_namespace())
        return [e for e in self.get_publishers_info_by_topic(CLOCK_TOPIC) if (e.node_name, e.node_namespace) != own]

    def _watch_other_clock(self) -> None:
        """During playback: stop (exit code 2) as soon as another node publishes /clock."""
        others = self._other_clock_publishers()
        if others and not self.exit_request.is_set:
            self.stop()
            self.request_exit(
                EXIT_CONFIGURATION,
                f'another node publishes {CLOCK_TOPIC} ({_node_names(others)}) during replay: stopped '
                '(the simulator must not run during replay; allow_other_clock:=true to play anyway)',
            )

    def _refuse_other_clock(self, check_s: float) -> None:
        deadline = time.monotonic() + check_s
        while True:
            others = self._other_clock_publishers()
            if others:
                names_deadline = time.monotonic() + 1.0  # node names arrive after the endpoint
                unnamed = any(e.node_name.startswith('_NODE_') for e in others)
                while unnamed and time.monotonic() < names_deadline:
                    time.sleep(0.1)
                    others = self._other_clock_publishers() or others
                    unnamed = any(e.node_name.startswith('_NODE_') for e in others)
                raise PlayerConfigError(
                    f'another node publishes {CLOCK_TOPIC} ({_node_names(others)}): stop it (the simulator must '
                    f'not run during replay) or set allow_other_clock:=true'
                )
            if time.monotonic() >= deadline:
                return
            time.sleep(0.1)

    # -- services -------------------------------------------------------------------------

    def _on_pause(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = self.clock.set_paused(True)
        response.message = 'paused' if response.success else 'already paused'
        self._wake.set()
        return response

    def _on_resume(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = self.clock.set_paused(False)
        response.message = 'resumed' if response.success else 'not paused'
        self._wake.set()
        return response

    def _on_play_next(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if not self.clock.paused:
            response.success, response.message = False, 'play_next works while paused only'
        elif self.done.is_set():
            response.success, response.message = False, 'the bag has been played to its end'
        else:
            self._steps += 1
            response.success, response.message = True, 'publishing the next message'
        self._wake.set()
        return response

    # -- playback -------------------------------------------------------------------------

    def _publish_clock(self, stamp_ns: int) -> None:
        if self._clock_pub is None or stamp_ns == self._last_clock:
            return
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(stamp_ns, 1_000_000_000)
        self._clock_pub.publish(msg)
        self._last_clock = stamp_ns

    def _wait_for(self, stamp_ns: int) -> bool:
        """Block until the bag time reaches ``stamp_ns`` (or a play_next step); False on stop."""
        next_clock = time.monotonic()
        while not self._stop.is_set():
            if self.clock.paused and self._steps > 0:
                self._steps -= 1
                self.clock.reset(stamp_ns)
                return True
            remaining = self.clock.wall_until(stamp_ns)
            if remaining <= 0:
                return True
            now = time.monotonic()
            if now >= next_clock:
                self._publish_clock(self.clock.now())
                next_clock = now + self._clock_period
            self._wake.wait(min(remaining, next_clock - now, 0.1))
            self._wake.clear()
        return False

    def play_once(self) -> bool:
        """Play the selected topics from the start offset to the end; False if stopped."""
        self.clock.reset(self.start_ns)
        names = [t.name for t in self.topics]
        for msg in self.bag.messages(names, start_ns=self.start_ns):
            if not self._wait_for(msg.log_time):
                return False
            self._publish_clock(msg.log_time)
            self._replay_pubs[msg.topic].publish(msg.data)
            self.published += 1
        return not self._stop.is_set()

    def run(self) -> None:
        """The playback thread: delay, play (and loop) until done or stopped, then end the run."""
        try:
            if self._stop.wait(self._delay):
                return
            started = time.monotonic()
            while self.play_once() and self._loop:
                self.get_logger().info('looping')
            if self._stop.is_set():
                return
            unacked = self._wait_for_acknowledgements()
            self.get_logger().info(
                f'played {self.published} messages in {time.monotonic() - started:.3f} s'
                + (
                    f'; not acknowledged by every subscriber within {self._ack_timeout:g} s: {unacked}'
                    if unacked
                    else ''
                )
            )
            if self.exit_when_done:
                self.request_exit(reason='the bag has been played')
        except Exception as exc:  # noqa: BLE001 - ends the run with exit code 1
            self.request_exit(EXIT_FAILURE, f'playback failed: {type(exc).__name__}: {exc}')
        finally:
            self.done.set()

    def _wait_for_acknowledgements(self) -> list[str]:
        """Wait until subscribers acknowledged every reliable message; the topics that did not in time."""
        deadline = time.monotonic() + self._ack_timeout
        publishers = dict(self._replay_pubs)
        if self._clock_pub is not None:
            publishers[CLOCK_TOPIC] = self._clock_pub
        late = []
        for topic, publisher in publishers.items():
            remaining = max(0.0, deadline - time.monotonic())
            if not publisher.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9))):
                late.append(topic)
        return late

    def on_start(self) -> None:
        self._thread.start()

    def on_shutdown(self) -> None:
        self.stop()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()


def main(args: list[str] | None = None) -> int:
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    return run_node(lambda: Player(bag_path=argv[0] if argv else None), name='player', args=args)


if __name__ == '__main__':
    raise SystemExit(main())
