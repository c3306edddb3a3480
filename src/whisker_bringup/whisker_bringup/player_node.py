"""``player``: replay a rosbag2 MCAP bag with its original types and QoS, and ``/clock``.

Publishes the recorded serialized messages as they are (no deserialization) on publishers
of the recorded types, with the QoS adapted from the recorded offers
(:func:`whisker_bringup.bag.rosqos.replay_qos`). Time follows the bag: ``/clock`` carries the
bag's log time at ``clock_rate_hz`` and before every message, so nodes run with
``use_sim_time:=true`` during replay. If the bag itself contains ``/clock`` and it is played,
those recorded messages are the clock and none is generated. Because a second clock would
make time jump, the player refuses to start while another node publishes ``/clock`` unless
``allow_other_clock:=true``.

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

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.expand_topic_name import expand_topic_name
from rclpy.node import Node
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from whisker_bringup.bag.metadata import BagError
from whisker_bringup.bag.reader import open_bag
from whisker_bringup.bag.rosqos import message_class, replay_qos
from whisker_bringup.bag.selection import TopicSelection
from whisker_sim.launcher_link import end_with_launcher
from whisker_sim.qos import CLOCK
from whisker_sim.ros_params import declare_defaults

PACKAGE = 'whisker_bringup'
CLOCK_TOPIC = '/clock'


class PlayerConfigError(ValueError):
    """The player cannot start (the message says why and what to change)."""


class PlaybackClock:
    """Maps wall (monotonic) time to bag time at a rate; pausable. ROS-free and thread-safe."""

    def __init__(self, bag_time_ns: int, *, rate: float, paused: bool = False,
                 monotonic: Any = time.monotonic) -> None:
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


class Player(Node):
    """Plays one bag (see the module docstring); :meth:`run` is the playback loop."""

    def __init__(self, *, bag_path: str | None = None) -> None:
        super().__init__('player')
        p = declare_defaults(self, PACKAGE, 'player')
        path = bag_path or p['bag']
        if not path:
            raise PlayerConfigError(
                'no bag given: pass the bag directory as the first argument or -p bag:=<dir>')
        self.bag = open_bag(path)
        names = [expand_topic_name(n, self.get_name(), self.get_namespace()) for n in p['topics'] if n]
        selects = TopicSelection.from_parameters(names, p['regex'], p['exclude_regex'], include_hidden=True)
        self.topics = [t for t in self.bag.metadata.topics if selects(t.name)]
        if not self.topics:
            raise PlayerConfigError(f'{self.bag.path}: no recorded topic matches {selects.describe()} '
                                    f'(recorded: {[t.name for t in self.bag.metadata.topics]})')
        self._rate = float(p['rate'])
        if self._rate < 0:
            raise PlayerConfigError(f'parameter rate must be >= 0 (0: as fast as possible), got {self._rate}')
        self._loop = bool(p['loop'])
        self._offset_ns = int(float(p['start_offset_s']) * 1e9)
        if self._offset_ns < 0:
            raise PlayerConfigError(f'parameter start_offset_s must be >= 0, got {p["start_offset_s"]}')
        self._delay = max(0.0, float(p['delay_s']))
        self.exit_when_done = bool(p['exit_when_done'])
        bag_has_clock = any(t.name == CLOCK_TOPIC for t in self.topics)
        self._make_clock = bool(p['publish_clock']) and not bag_has_clock
        clock_rate = float(p['clock_rate_hz'])
        self._clock_period = 1.0 / clock_rate if clock_rate > 0 else float('inf')
        if (self._make_clock or bag_has_clock) and not p['allow_other_clock']:
            self._refuse_other_clock(float(p['clock_check_s']))

        self._replay_pubs: dict[str, Any] = {}
        for topic in self.topics:
            qos = replay_qos(topic.offered_qos_profiles, depth=int(p['qos_depth']))
            self._replay_pubs[topic.name] = self.create_publisher(message_class(topic.type), topic.name, qos)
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
        self.get_logger().info(
            f'playing {self.bag.path} ({self.bag.metadata.message_count} messages, '
            f'{self.bag.metadata.duration_ns / 1e9:.3f} s): {[t.name for t in self.topics]} '
            f'at rate {self._rate}'
            f'{", looping" if self._loop else ""}{", paused" if self.clock.paused else ""}')

    def _refuse_other_clock(self, check_s: float) -> None:
        deadline = time.monotonic() + check_s
        while True:
            others = self.get_publishers_info_by_topic(CLOCK_TOPIC)
            if others:
                names_deadline = time.monotonic() + 1.0  # node names arrive after the endpoint
                unnamed = any(e.node_name.startswith('_NODE_') for e in others)
                while unnamed and time.monotonic() < names_deadline:
                    time.sleep(0.1)
                    others = self.get_publishers_info_by_topic(CLOCK_TOPIC) or others
                    unnamed = any(e.node_name.startswith('_NODE_') for e in others)
                nodes = sorted({'a node not yet named' if e.node_name.startswith('_NODE_')
                                else f'{e.node_namespace.rstrip("/")}/{e.node_name}' for e in others})
                raise PlayerConfigError(
                    f'another node publishes {CLOCK_TOPIC} ({", ".join(nodes)}): stop it (the simulator must '
                    f'not run during replay) or set allow_other_clock:=true')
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
        """The playback thread: delay, then play (and loop) until done or stopped."""
        try:
            if self._stop.wait(self._delay):
                return
            started = time.monotonic()
            while self.play_once() and self._loop:
                self.get_logger().info('looping')
            self.get_logger().info(f'played {self.published} messages in {time.monotonic() - started:.3f} s')
        finally:
            self.done.set()

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()


def main(args: list[str] | None = None) -> int:
    end_with_launcher()
    rclpy.init(args=args)
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    player = None
    thread = None
    status = 0
    try:
        player = Player(bag_path=argv[0] if argv else None)
        executor = SingleThreadedExecutor()
        executor.add_node(player)
        thread = threading.Thread(target=player.run, name='playback', daemon=True)
        thread.start()
        while rclpy.ok() and not (player.done.is_set() and player.exit_when_done):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (BagError, PlayerConfigError, ImportError, ValueError) as exc:
        print(f'[player] error: {exc}', file=sys.stderr, flush=True)
        status = 1
    finally:
        if player is not None:
            player.stop()
            if thread is not None:
                thread.join(timeout=5.0)
            player.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())
