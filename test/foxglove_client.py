"""A client of the Foxglove WebSocket protocol for tests, and a reader of what it receives.

The protocol (https://github.com/foxglove/ws-protocol): JSON text frames ``serverInfo``,
``advertise``, ``unadvertise``, ``status`` from the server, ``subscribe``/``unsubscribe`` from
the client; binary frames from the server with a one-byte opcode: 1 message data (uint32
subscription id, uint64 log time [ns], payload), 2 time (uint64 [ns]); little-endian. The
Foxglove SDK's server names the subprotocol ``foxglove.sdk.v1`` (the same protocol as
``foxglove.websocket.v1``, renamed); the client offers both, as the Foxglove app does.

:func:`protobuf_fields` reads the protobuf wire format far enough to check the
``foxglove.SceneUpdate`` messages of the viewer bridge without a protobuf library.
"""

from __future__ import annotations

import json
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']
OP_MESSAGE_DATA = 1
OP_TIME = 2


@dataclass
class Received:
    """One message data frame: the subscription's channel topic, the log time, the payload."""

    topic: str
    log_time_ns: int
    payload: bytes


@dataclass
class FoxgloveClient:
    """A connection to a Foxglove WebSocket server; ``poll`` reads what arrives."""

    url: str
    open_timeout: float = 10.0
    server_info: dict[str, Any] | None = None
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)  # topic -> advertised channel
    received: list[Received] = field(default_factory=list)
    times_ns: list[int] = field(default_factory=list)
    _subscriptions: dict[int, str] = field(default_factory=dict)  # subscription id -> topic

    def __post_init__(self) -> None:
        self._connection = connect(self.url, subprotocols=SUBPROTOCOLS, open_timeout=self.open_timeout, max_size=None)
        self.ws = self._connection.__enter__()

    def __enter__(self) -> FoxgloveClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def subprotocol(self) -> str | None:
        return self.ws.subprotocol

    def poll(self, timeout: float) -> bool:
        """Read one frame if one arrives within ``timeout`` seconds; whether one did."""
        try:
            frame = self.ws.recv(timeout=timeout)
        except TimeoutError:
            return False
        if isinstance(frame, str):
            message = json.loads(frame)
            op = message.get('op')
            if op == 'serverInfo':
                self.server_info = message
            elif op == 'advertise':
                for channel in message['channels']:
                    self.channels[channel['topic']] = channel
            elif op == 'unadvertise':
                gone = set(message['channelIds'])
                self.channels = {t: c for t, c in self.channels.items() if c['id'] not in gone}
            return True
        opcode = frame[0]
        if opcode == OP_MESSAGE_DATA:
            subscription, log_time = struct.unpack_from('<IQ', frame, 1)
            self.received.append(Received(self._subscriptions[subscription], log_time, bytes(frame[13:])))
        elif opcode == OP_TIME:
            self.times_ns.append(struct.unpack_from('<Q', frame, 1)[0])
        return True

    def wait(self, predicate: Callable[[], bool], *, timeout: float, what: str) -> None:
        """Poll until ``predicate`` holds; TimeoutError naming ``what`` otherwise."""
        deadline = time.monotonic() + timeout
        while not predicate():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(
                    f'{what}: not after {timeout:.0f} s (channels {sorted(self.channels)}, '
                    f'{len(self.received)} messages)'
                )
            try:
                self.poll(min(remaining, 0.2))
            except ConnectionClosed as exc:
                raise ConnectionError(f'{what}: the server closed the connection ({exc})') from None

    def subscribe(self, *topics: str) -> None:
        """Subscribe to the advertised channels of ``topics``."""
        subscriptions = []
        for topic in topics:
            sub_id = len(self._subscriptions) + 1
            self._subscriptions[sub_id] = topic
            subscriptions.append({'id': sub_id, 'channelId': self.channels[topic]['id']})
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subscriptions}))

    def unsubscribe_all(self) -> None:
        self.ws.send(json.dumps({'op': 'unsubscribe', 'subscriptionIds': list(self._subscriptions)}))

    def messages(self, topic: str) -> list[Received]:
        return [r for r in self.received if r.topic == topic]

    def close(self) -> None:
        self._connection.__exit__(None, None, None)


def protobuf_fields(data: bytes) -> dict[int, list[Any]]:
    """The fields of one protobuf message: field number -> values in order (varints and fixed
    numbers as int, length-delimited fields as bytes, to be read again as a sub-message)."""
    fields: dict[int, list[Any]] = {}
    i = 0

    def varint() -> int:
        nonlocal i
        value, shift = 0, 0
        while True:
            byte = data[i]
            i += 1
            value |= (byte & 0x7F) << shift
            if byte < 0x80:
                return value
            shift += 7

    while i < len(data):
        key = varint()
        number, wire = key >> 3, key & 7
        if wire == 0:
            value: Any = varint()
        elif wire == 1:
            value, i = struct.unpack_from('<Q', data, i)[0], i + 8
        elif wire == 2:
            length = varint()
            value, i = bytes(data[i : i + length]), i + length
        elif wire == 5:
            value, i = struct.unpack_from('<I', data, i)[0], i + 4
        else:
            raise ValueError(f'protobuf wire type {wire} (field {number}) not supported')
        fields.setdefault(number, []).append(value)
    return fields


# Field numbers of foxglove.SceneUpdate / SceneEntity / Timestamp (the SDK's protobuf schemas).
SCENE_UPDATE_DELETIONS, SCENE_UPDATE_ENTITIES = 1, 2
ENTITY_TIMESTAMP, ENTITY_FRAME_ID, ENTITY_ID = 1, 2, 3
ENTITY_PRIMITIVES = {'cubes': 8, 'spheres': 9, 'cylinders': 10, 'lines': 11, 'triangles': 12, 'texts': 13}


@dataclass(frozen=True)
class SceneEntitySummary:
    """What a test checks of one decoded SceneEntity."""

    id: str
    frame_id: str
    stamp_ns: int
    primitives: dict[str, int]  # kind -> how many


def scene_entities(payload: bytes) -> list[SceneEntitySummary]:
    """The entities of a protobuf ``foxglove.SceneUpdate``."""
    out = []
    for raw in protobuf_fields(payload).get(SCENE_UPDATE_ENTITIES, []):
        entity = protobuf_fields(raw)
        stamp = protobuf_fields(entity.get(ENTITY_TIMESTAMP, [b''])[0])
        sec, nsec = stamp.get(1, [0])[0], stamp.get(2, [0])[0]
        out.append(
            SceneEntitySummary(
                id=entity.get(ENTITY_ID, [b''])[0].decode(),
                frame_id=entity.get(ENTITY_FRAME_ID, [b''])[0].decode(),
                stamp_ns=sec * 1_000_000_000 + nsec,
                primitives={kind: len(entity.get(number, [])) for kind, number in ENTITY_PRIMITIVES.items()},
            )
        )
    return out
