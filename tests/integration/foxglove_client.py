"""A plain WebSocket client of Foxglove's protocol, for the tests (no Foxglove code).

The protocol (ws-protocol v1; foxglove-sdk 0.30 names its subprotocol
``foxglove.sdk.v1`` and refuses a client that offers only ``foxglove.websocket.v1``):
the server sends ``serverInfo`` and ``advertise`` as JSON text frames; the client
sends ``subscribe`` with its own subscription ids; each message arrives as a binary
frame: opcode 0x01, subscription id (u32 LE), log time (u64 LE, ns), payload. A
playback control request (binary, opcode 0x03) is: command (u8: 0 play, 1 pause),
speed (f32 LE), has-seek (u8), seek time (u64 LE, ns), request id (u32 LE length,
UTF-8).
"""

from __future__ import annotations

import json
import socket
import struct
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import ClientConnection, connect

from tests.tiers import liveness_s

SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]


@dataclass
class Received:
    topic: str
    log_time_ns: int
    payload: bytes

    @property
    def json(self) -> Any:
        return json.loads(self.payload)


@dataclass
class FoxgloveClient:
    ws: ClientConnection
    server_info: dict[str, Any] = field(default_factory=dict)
    channels: dict[int, dict[str, Any]] = field(default_factory=dict)  # id -> advertised
    subscribed: dict[int, int] = field(default_factory=dict)  # subscription id -> channel id
    messages: list[Received] = field(default_factory=list)
    counts: Counter[str] = field(default_factory=Counter)  # messages per topic
    other_binary: list[bytes] = field(default_factory=list)

    @classmethod
    def connect(cls, port: int, timeout_s: float = 30.0, max_queue: int | None = 64,
                alive: Callable[[], bool] = lambda: True,
                rcvbuf: int | None = None) -> FoxgloveClient:
        """Connect once the server listens (retrying until ``timeout_s``, or until
        ``alive()`` is false); ``rcvbuf``: the socket's receive buffer (bytes)."""
        deadline = time.monotonic() + liveness_s(timeout_s)
        while True:
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            try:
                if rcvbuf is not None:
                    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
                sock.settimeout(5)
                sock.connect(("127.0.0.1", port))
                ws = connect(f"ws://127.0.0.1:{port}", sock=sock, subprotocols=SUBPROTOCOLS,
                             max_queue=max_queue, open_timeout=5, close_timeout=1)
                # a connection that outlives a `with` block; close() ends it
                return cls(ws.__enter__())
            except (OSError, InvalidStatus, TimeoutError):
                sock.close()
                if time.monotonic() > deadline or not alive():
                    raise
                time.sleep(0.2)

    def topics(self) -> dict[str, int]:
        return {c["topic"]: cid for cid, c in self.channels.items()}

    def pump(self, until: Callable[[], bool], timeout_s: float) -> bool:
        """Read frames until ``until()`` holds (True) or ``timeout_s`` passes (False)."""
        deadline = time.monotonic() + liveness_s(timeout_s)
        while not until():
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            try:
                frame = self.ws.recv(timeout=min(left, 0.5))
            except TimeoutError:
                continue
            except ConnectionClosed:
                return until()
            self._take(frame)
        return True

    def _take(self, frame: str | bytes) -> None:
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg["op"] == "serverInfo":
                self.server_info = msg
            elif msg["op"] == "advertise":
                for ch in msg["channels"]:
                    self.channels[ch["id"]] = ch
            elif msg["op"] == "unadvertise":
                for cid in msg["channelIds"]:
                    self.channels.pop(cid, None)
            return
        if frame[0] != 0x01:
            self.other_binary.append(frame)
            return
        sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
        topic = self.channels[self.subscribed[sub_id]]["topic"]
        self.messages.append(Received(topic, log_time, frame[13:]))
        self.counts[topic] += 1

    def subscribe(self, topics: list[str]) -> None:
        ids = self.topics()
        subs = []
        for topic in topics:
            sub_id = len(self.subscribed) + 1
            self.subscribed[sub_id] = ids[topic]
            subs.append({"id": sub_id, "channelId": ids[topic]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def playback(self, play: bool = True, speed: float = 1.0, seek_ns: int | None = None,
                 request_id: str = "test") -> None:
        rid = request_id.encode()
        self.ws.send(struct.pack("<BBfBQI", 0x03, 0 if play else 1, speed,
                                 seek_ns is not None, seek_ns or 0, len(rid)) + rid)

    def close(self) -> None:
        self.ws.close()
