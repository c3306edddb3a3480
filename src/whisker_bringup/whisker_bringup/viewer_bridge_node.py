"""The ``viewer_bridge`` node: the running graph, live in Foxglove.

A Foxglove WebSocket server (Foxglove SDK) on ``host:port`` (default ws://127.0.0.1:8765)
with these channels:

* ``viewer/scene`` (``foxglove.SceneUpdate``): the 3D scene, one entity per marker of
  ``whiskers/markers`` (whiskers, orange while touching; contact points; head, follicle case,
  objects, the stage pole), stamped with the markers' simulation time;
* ``viewer/hall`` (JSON, :data:`whisker_bringup.viewer.HALL_SCHEMA`): the 1 kHz Hall output in
  blocks of ``1 / deflection_rate`` simulated seconds, per whisker the block mean and min/max of
  x and y, each block logged at the simulation time of its first sample;
* every topic of ``topics`` and ``state_topics`` under its own ROS name, forwarded unchanged
  (serialized CDR with the ``ros2msg`` schema, as in the project's bags, so the same panels
  read both), the state topics at most ``state_rate`` times per simulated second.

Log times are simulation times: the stamp of each message's header (read from the bytes for
forwarded topics). The server advertises the time capability and broadcasts the newest
simulation time it has seen, so Foxglove's clock follows the simulator; when simulation time
goes back (``sim/reset``) the server starts a new session and the viewers clear their buffers.

ROS topics are subscribed only while a Foxglove client subscribes to a channel they feed
(looked at every 0.12 s), so an idle bridge costs the graph nothing, and best effort
(``whisker_common.qos.VIEWER``; latched topics transient-local): a slow viewer loses samples
but never holds a publisher back. The subscriptions belong to a second, hidden node of the
process that no executor spins: every ``TAKE_S`` (40 ms) the bridge takes what has queued on
each of them, so a stream of thousands of messages per second (the sim at full speed) costs
25 wake-ups a second instead of one executor round per message; the Hall samples are read
straight from the serialized messages. The conversions are in :mod:`whisker_bringup.viewer`.

A port out of range or in use, or an address that is not this machine's, stops the node at
start with one line naming it (exit code 2).
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import foxglove
import rclpy
from foxglove.channels import SceneUpdateChannel
from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy
from rclpy.subscription import Subscription
from visualization_msgs.msg import MarkerArray

from whisker_bringup.bag.msgdef import DefinitionNotFoundError, message_definition
from whisker_bringup.bag.rosqos import message_class
from whisker_bringup.viewer import (
    HALL_SCHEMA,
    DeflectionReader,
    HallDecimator,
    RateLimiter,
    SceneConverter,
    ViewerConfigError,
    cdr_stamp_ns,
    foxglove_scene_update,
    hall_block_samples,
    hall_json,
    stamp_leads,
    start_server,
)
from whisker_common.node_parameters import declare_parameters
from whisker_common.qos import LATCHED, VIEWER
from whisker_common.runtime import ConfigurationError, ManagedNode, run_node
from whisker_interfaces.msg import WhiskerDeflection

PACKAGE = 'whisker_bringup'
#: [s] wall-clock period of taking the queued messages of every subscription.
TAKE_S = 0.04
#: Takes between two looks at the clients' subscriptions and broadcasts of the time (0.12 s).
TAKES_PER_TICK = 3
#: Most messages taken from one subscription per take (VIEWER's depth: its whole queue).
TAKE_MAX = 1000
#: [ns] simulation time going back by more than this is a new run (sim/reset): new session.
TIME_BACK_NS = 1_000_000_000


@dataclass
class Route:
    """One Foxglove channel and the ROS topic feeding it (``handle`` takes each message: the
    deserialized message, or the CDR bytes when ``raw``) while a client watches it."""

    channel: Any
    source: str
    msg_type: type
    raw: bool
    qos: Callable[[], Any]
    handle: Callable[[Any], None]
    subscription: Subscription | None = None


def topic_list(values: list[str]) -> list[str]:
    """A list parameter without its empty entries ([''] is how an empty list is written)."""
    return [v for v in values if v]


class ViewerBridgeNode(ManagedNode):
    """Thin ROS side of the viewer: subscriptions on demand, conversions in ``viewer``."""

    def __init__(self) -> None:
        super().__init__('viewer_bridge')
        p = declare_parameters(self, PACKAGE, 'viewer_bridge')
        self._deflection_rate = float(p['deflection_rate'])
        self._state_rate = float(p['state_rate'])
        self._wanted: dict[str, bool] = {}  # resolved forwarded topic -> rate-limited
        for name in topic_list(list(p['topics'])):
            self._wanted[self.resolve_topic_name(name)] = False
        for name in topic_list(list(p['state_topics'])):
            self._wanted[self.resolve_topic_name(name)] = True
        self._routes: dict[str, Route] = {}
        self._limiters: list[RateLimiter] = []
        self._warned: set[str] = set()
        self._latest_ns: int | None = None
        self._broadcast_ns: int | None = None
        self._scene = SceneConverter()
        self._read_deflection = DeflectionReader()
        self._decimator: HallDecimator | None = None
        self._decimator_key: tuple[float, int] | None = None
        try:
            self._server = start_server(host=str(p['host']), port=int(p['port']), name=str(p['server_name']))
        except ViewerConfigError as exc:
            raise ConfigurationError(str(exc)) from None
        # The subscriptions' node: never spun (see the module docstring); names come resolved.
        self._taker = rclpy.create_node(
            f'_{self.get_name()}_taker',
            namespace=self.get_namespace(),
            context=self.context,
            use_global_arguments=False,
            enable_rosout=False,
            start_parameter_services=False,
        )
        if p['scene_topic']:
            self._scene_channel = SceneUpdateChannel(self.resolve_topic_name('viewer/scene'))
            self._add_route(
                Route(
                    self._scene_channel,
                    self.resolve_topic_name(str(p['scene_topic'])),
                    MarkerArray,
                    False,
                    lambda: LATCHED,
                    self._on_markers,
                )
            )
        if p['deflection_topic']:
            self._hall_channel = foxglove.Channel(self.resolve_topic_name('viewer/hall'), schema=HALL_SCHEMA)
            self._add_route(
                Route(
                    self._hall_channel,
                    self.resolve_topic_name(str(p['deflection_topic'])),
                    WhiskerDeflection,
                    True,
                    lambda: VIEWER,
                    self._on_deflection,
                )
            )
        self._takes = 0
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(TAKE_S, self._take, clock=steady)
        self.create_timer(float(p['discovery_period_s']), self._discover, clock=steady)
        self.get_logger().info(
            f'Foxglove WebSocket server on ws://{p["host"]}:{self._server.port} (Foxglove: Open connection '
            f"-> ws://localhost:{self._server.port}); channels follow the viewers' subscriptions"
        )

    # -- channels and subscriptions ---------------------------------------------------------

    def _add_route(self, route: Route) -> None:
        self._routes[route.channel.topic()] = route

    def on_start(self) -> None:
        self._discover()

    def _discover(self) -> None:
        """Advertise a channel for every wanted topic that has appeared, with its schema."""
        forwarded = {r.source for r in self._routes.values()}
        for topic, types in self.get_topic_names_and_types():
            if topic not in self._wanted or topic in forwarded:
                continue
            if len(types) != 1:
                self._warn_once(topic, f'{topic} has several types {types}; not forwarded')
                continue
            try:
                definition = message_definition(types[0])
                msg_type = message_class(types[0])
            except (DefinitionNotFoundError, ImportError, ValueError) as exc:
                self._warn_once(topic, f'{topic}: no definition of {types[0]} ({exc}); not forwarded')
                continue
            schema = foxglove.Schema(name=types[0], encoding='ros2msg', data=definition.encode())
            channel = foxglove.Channel(topic, schema=schema, message_encoding='cdr')
            limiter = RateLimiter(self._state_rate if self._wanted[topic] else 0.0)
            self._limiters.append(limiter)
            self._add_route(
                Route(
                    channel,
                    topic,
                    msg_type,
                    True,
                    functools.partial(self._qos_of, topic),
                    self._forwarder(channel, limiter, stamp_leads(definition)),
                )
            )

    def _qos_of(self, topic: str) -> Any:
        """Transient-local where every publisher latches (a viewer then gets the last state), else VIEWER."""
        offered = [e.qos_profile for e in self.get_publishers_info_by_topic(topic)]
        if offered and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered):
            return LATCHED
        return VIEWER

    def _tick(self) -> None:
        """Subscribe what the viewers watch, unsubscribe the rest; broadcast the newest sim time."""
        for route in self._routes.values():
            watched = route.channel.has_sinks()
            if watched and route.subscription is None:
                route.subscription = self._taker.create_subscription(
                    route.msg_type, route.source, _unused, route.qos(), raw=route.raw
                )
                self.get_logger().info(f'a viewer subscribed to {route.channel.topic()}: taking {route.source}')
            elif not watched and route.subscription is not None:
                self._taker.destroy_subscription(route.subscription)
                route.subscription = None
                self.get_logger().info(f'no viewer on {route.channel.topic()}: released {route.source}')
        if self._latest_ns is not None and self._latest_ns != self._broadcast_ns:
            self._server.broadcast_time(self._latest_ns)
            self._broadcast_ns = self._latest_ns

    def _take(self) -> None:
        """Hand every message queued on the watched subscriptions to its route; every
        TAKES_PER_TICK, follow the clients (``_tick``)."""
        self._takes += 1
        if self._takes % TAKES_PER_TICK == 1:
            self._tick()
        for route in self._routes.values():
            subscription = route.subscription
            if subscription is None:
                continue
            handle = subscription.handle
            for _ in range(TAKE_MAX):
                with handle:
                    taken = handle.take_message(route.msg_type, route.raw)
                if taken is None:
                    break
                route.handle(taken[0])

    def _warn_once(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warn(text)

    # -- time ----------------------------------------------------------------------------

    def _saw(self, t_ns: int) -> None:
        """Keep the newest simulation time; a jump back is a new run and a new viewer session."""
        latest = self._latest_ns
        if latest is not None and t_ns < latest - TIME_BACK_NS:
            self.get_logger().info(
                f'simulation time went back from {latest * 1e-9:.3f} s to '
                f'{t_ns * 1e-9:.3f} s: new session for the viewers'
            )
            self._server.clear_session()
            if self._decimator is not None:
                self._decimator.reset()
            for limiter in self._limiters:
                limiter.reset()
            self._latest_ns = t_ns
        elif latest is None or t_ns > latest:
            self._latest_ns = t_ns

    # -- callbacks -----------------------------------------------------------------------

    def _on_markers(self, msg: MarkerArray) -> None:
        update = self._scene.update(msg.markers)
        for kind in self._scene.skipped:
            self._warn_once(
                f'marker type {kind}', f'markers of type {kind} have no Foxglove counterpart here; not shown'
            )
        if update is None:
            return
        self._saw(update.stamp_ns)
        self._scene_channel.log(foxglove_scene_update(update), log_time=update.stamp_ns)

    def _on_deflection(self, data: bytes) -> None:
        try:
            msg = self._read_deflection(data)
        except (ValueError, struct.error) as exc:
            self._warn_once('deflection', f'unreadable whiskers/deflection message ({exc}); skipped')
            return
        self._saw(msg.stamp_ns)
        key = (msg.sample_period, len(msg.whisker_names))
        if key != self._decimator_key:
            try:
                block_samples = hall_block_samples(self._deflection_rate, msg.sample_period)
            except ValueError as exc:
                self._warn_once('sample_period', f'{msg.sample_period!r} s sample period: {exc}')
                return
            self._decimator, self._decimator_key = HallDecimator(block_samples), key
        assert self._decimator is not None  # set together with its key
        for block in self._decimator.add(
            msg.hall,
            first_sample_index=msg.first_sample_index,
            stamp_ns=msg.stamp_ns,
            sample_period_ns=round(msg.sample_period * 1e9),
        ):
            self._hall_channel.log(hall_json(block, msg.whisker_names), log_time=block.stamp_ns)

    def _forwarder(self, channel: Any, limiter: RateLimiter, stamped: bool) -> Callable[[bytes], None]:
        """The raw callback of one forwarded topic: log time from the header, rate limit, log."""
        log = channel.log

        def forward(data: bytes) -> None:
            t = cdr_stamp_ns(data) if stamped else None
            if t is None:
                t = self._latest_ns if self._latest_ns is not None else self.get_clock().now().nanoseconds
            else:
                self._saw(t)
            if limiter.admit(t):
                log(data, log_time=t)

        return forward

    def on_shutdown(self) -> None:
        self._server.stop()
        self._taker.destroy_node()


def _unused(_msg: Any) -> None:
    """The subscriptions' callback: never called (their node is not spun; ``_take`` takes)."""


def main(args: list[str] | None = None) -> int:
    return run_node(ViewerBridgeNode, name='viewer_bridge', args=args)


if __name__ == '__main__':
    raise SystemExit(main())
