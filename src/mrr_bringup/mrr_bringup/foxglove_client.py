"""A minimal client of the Foxglove WebSocket protocol, for checks and benchmarks. No rclpy.

It speaks what the Foxglove app speaks to the view (subprotocol ``foxglove.sdk.v1``, the
``foxglove.websocket.v1`` messages): it reads ``serverInfo``, ``advertise`` and
``advertiseServices``, subscribes to channels, receives binary message data (opcode 1:
subscription id, log time, payload) and calls services (opcode 2 out, 3 back). Payloads are
decoded the way a viewer does, from the advertised schema: ``ros2msg`` + CDR with
``mcap_ros2``'s decoder, ``protobuf`` with the FileDescriptorSet (base64 in the advertisement),
JSON as JSON.
"""

from __future__ import annotations

import asyncio
import base64
import json
import struct
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

SUBPROTOCOL = "foxglove.sdk.v1"
_MESSAGE_DATA = 1
_SERVICE_CALL_REQUEST = 2
_SERVICE_CALL_RESPONSE = 3


@dataclass
class Received:
    """A message received on a subscription."""

    topic: str
    log_time: int
    payload: bytes
    at: float  # time.monotonic() when it arrived


def decoder_for(channel: dict[str, Any]) -> Callable[[bytes], Any]:
    """A function decoding this advertised channel's payloads.

    Raises:
        ValueError: an encoding this client does not know.
    """
    encoding = channel["encoding"]
    if encoding == "json":
        return json.loads
    if encoding == "cdr" and channel.get("schemaEncoding") == "ros2msg":
        from mcap_ros2._dynamic import generate_dynamic

        decoders = generate_dynamic(channel["schemaName"], channel["schema"])
        return decoders[channel["schemaName"]]
    if encoding == "protobuf":
        from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

        files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
        pool = descriptor_pool.DescriptorPool()
        for f in files.file:
            pool.Add(f)
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))
        return cls.FromString
    raise ValueError(f"no decoder for {encoding}/{channel.get('schemaEncoding')}")


@dataclass
class FoxgloveClient:
    """One connection to a Foxglove WebSocket server (use ``async with``)."""

    url: str
    server_info: dict[str, Any] = field(default_factory=dict)
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)  # by topic
    services: dict[str, dict[str, Any]] = field(default_factory=dict)  # by name
    received: list[Received] = field(default_factory=list)
    keep_payloads: bool = True
    counts: dict[str, int] = field(default_factory=dict)
    _ws: Any = None
    _subs: dict[int, str] = field(default_factory=dict)
    _replies: dict[int, bytes] = field(default_factory=dict)
    _task: Any = None

    async def __aenter__(self) -> FoxgloveClient:
        import websockets

        self._ws = await websockets.connect(self.url, subprotocols=[SUBPROTOCOL], max_size=None)
        self._task = asyncio.get_running_loop().create_task(self._read())
        return self

    async def __aexit__(self, *exc: object) -> None:
        self._task.cancel()
        await self._ws.close()

    async def _read(self) -> None:
        async for frame in self._ws:
            if isinstance(frame, str):
                msg = json.loads(frame)
                op = msg.get("op")
                if op == "serverInfo":
                    self.server_info = msg
                elif op == "advertise":
                    for channel in msg["channels"]:
                        self.channels[channel["topic"]] = channel
                elif op == "unadvertise":
                    gone = set(msg["channelIds"])
                    self.channels = {t: c for t, c in self.channels.items() if c["id"] not in gone}
                elif op == "advertiseServices":
                    for service in msg["services"]:
                        self.services[service["name"]] = service
                continue
            if frame[0] == _MESSAGE_DATA:
                sub, log_time = struct.unpack_from("<IQ", frame, 1)
                topic = self._subs.get(sub, "")
                self.counts[topic] = self.counts.get(topic, 0) + 1
                if self.keep_payloads:
                    self.received.append(Received(topic, log_time, frame[13:], time.monotonic()))
            elif frame[0] == _SERVICE_CALL_RESPONSE:
                _service, call, length = struct.unpack_from("<III", frame, 1)
                self._replies[call] = frame[13 + length :]

    async def wait_for(self, condition: Callable[[], bool], timeout: float) -> bool:
        """Wait until ``condition()`` holds; False after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            await asyncio.sleep(0.02)
        return condition()

    async def subscribe(self, topics: Iterable[str]) -> None:
        """Subscribe to advertised channels by topic."""
        subscriptions = []
        for topic in topics:
            sub = len(self._subs) + 1
            self._subs[sub] = topic
            subscriptions.append({"id": sub, "channelId": self.channels[topic]["id"]})
        await self._ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    def first(self, topic: str) -> Received | None:
        """The first message received on ``topic``."""
        return next((r for r in self.received if r.topic == topic), None)

    async def call(self, name: str, request: dict[str, Any], timeout: float = 5.0) -> Any:
        """Call a JSON service; returns its decoded reply (None on timeout)."""
        call_id = len(self._replies) + 1000 + int(time.monotonic() * 1000) % 100000
        encoding = b"json"
        header = struct.pack("<BIII", _SERVICE_CALL_REQUEST, self.services[name]["id"], call_id,
                             len(encoding))  # fmt: skip
        await self._ws.send(header + encoding + json.dumps(request).encode())
        if not await self.wait_for(lambda: call_id in self._replies, timeout):
            return None
        return json.loads(self._replies[call_id])
