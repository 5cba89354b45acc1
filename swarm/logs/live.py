"""A Foxglove WebSocket server fed with the Foxglove messages of a run.

Foxglove's SDK (``foxglove-sdk``) runs the server on its own threads; each
:class:`FoxgloveServer` has its own SDK ``Context``, so its channels reach no
other sink. A channel is created (and advertised to the clients) on its first
message, with the JSON schema of :mod:`swarm.logs.foxglove`.

What the SDK does that we rely on (0.30, its ``start_server`` docs): ``Channel.log``
never waits for a client; each client has a queue of ``message_backlog_size``
(1024) messages, and when a client does not read, the oldest data message of its
queue is dropped; a client whose control queue fills is disconnected (we send it
the time at most 30 times a second). So a slow or stalled viewer costs the
feeding process the JSON and a copy, never a wait
(``tests/integration/test_foxglove_live.py`` stalls one). The server speaks the
WebSocket subprotocol ``foxglove.sdk.v1`` (the wire format of
``foxglove.websocket.v1`` under a new name); a client that offers only the old
name gets HTTP 400.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from typing import Any

import foxglove
from foxglove.websocket import Capability, ServerListener

from swarm.bus.codec import CodecError, decode
from swarm.logs import foxglove as fg
from swarm.logs.mirror import Fox, FoxgloveMirror

#: Topics published once a run whose last message a new subscriber gets again (the
#: SDK sends a client only what is logged after it subscribed).
LATCHED = ("/foxglove/path",)
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
#: Server time is sent to the clients at most this often (wall s).
TIME_EVERY_S = 1 / 30


class _Listener(ServerListener):
    """Counts the clients' subscriptions; hands playback requests to ``on_playback``."""

    def __init__(self, on_playback: Any = None) -> None:
        self.subscriptions = 0
        self.resend: set[str] = set()  # latched topics someone subscribed to since
        self._lock = threading.Lock()
        self._on_playback = on_playback
        self.first_subscription = threading.Event()

    def on_subscribe(self, _client: Any, channel: Any) -> None:
        with self._lock:
            self.subscriptions += 1
            if channel.topic in LATCHED:
                self.resend.add(channel.topic)
        self.first_subscription.set()

    def take_resend(self) -> set[str]:
        with self._lock:
            topics, self.resend = self.resend, set()
        return topics

    def on_unsubscribe(self, _client: Any, _channel: Any) -> None:
        with self._lock:
            self.subscriptions = max(0, self.subscriptions - 1)

    def on_playback_control_request(self, request: Any) -> Any:
        return None if self._on_playback is None else self._on_playback(request)


class FoxgloveServer:
    """One WebSocket server; :meth:`log` puts Foxglove messages on their channels.

    ``playback_range_ns`` (a recorded file's first and last log time) advertises
    the SDK's playback control: ``on_playback(request)`` answers the clients'
    play, pause, speed and seek requests with a ``PlaybackState``.
    """

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 name: str = "swarm", playback_range_ns: tuple[int, int] | None = None,
                 on_playback: Any = None) -> None:
        self._context = foxglove.Context()
        self.listener = _Listener(on_playback)
        caps = [Capability.Time]
        if playback_range_ns is not None:
            caps.append(Capability.PlaybackControl)
        self.server = foxglove.start_server(
            name=name, host=host, port=port, capabilities=caps, context=self._context,
            server_listener=self.listener, playback_time_range=playback_range_ns)
        self.host = host
        self._channels: dict[str, Any] = {}
        self._latched: dict[str, tuple[int, bytes]] = {}
        self._time_sent = 0.0
        self.sent = 0

    @property
    def port(self) -> int:
        return int(self.server.port)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    @property
    def watching(self) -> bool:
        """Whether any client is subscribed to any channel."""
        return self.listener.subscriptions > 0

    def log(self, log_time_ns: int, messages: Sequence[Fox]) -> None:
        """Put each message on its channel (schema: :data:`swarm.logs.foxglove.SCHEMAS`)
        at ``log_time_ns``."""
        self.resend_latched()
        for topic, schema, data in messages:
            self._log(self.declare(topic, schema), topic, log_time_ns, data)

    def declare(self, topic: str, schema: str, schema_data: bytes | None = None,
                encoding: str = "json") -> Any:
        """The channel of ``topic`` (advertised to the clients when it is new); the schema
        is :data:`swarm.logs.foxglove.SCHEMAS`'s unless ``schema_data`` is given."""
        channel = self._channels.get(topic)
        if channel is None:
            data = fg.dumps(fg.SCHEMAS[schema]) if schema_data is None else schema_data
            channel = self._channel(topic, schema, data, encoding)
        return channel

    def log_recorded(self, log_time_ns: int, topic: str, schema: str, schema_data: bytes,
                     encoding: str, data: bytes) -> None:
        """One message of a recorded file, on a channel of the file's own schema."""
        self._log(self.declare(topic, schema, schema_data, encoding), topic, log_time_ns, data)

    def _log(self, channel: Any, topic: str, log_time_ns: int, data: bytes) -> None:
        """Log, remember a latched topic's message, and keep the clients' clock at
        ``log_time_ns`` (at most every TIME_EVERY_S)."""
        channel.log(data, log_time=log_time_ns)
        self.sent += 1
        if topic in LATCHED:
            self._latched[topic] = (log_time_ns, data)
        now = time.monotonic()
        if now - self._time_sent >= TIME_EVERY_S:
            self._time_sent = now
            self.server.broadcast_time(log_time_ns)

    def resend_latched(self) -> None:
        """The last message of a latched topic again, after a new subscription to it
        (from the feeding thread: the SDK's callback only notes it)."""
        for topic in self.listener.take_resend():
            if topic in self._latched:
                log_time_ns, data = self._latched[topic]
                self._channels[topic].log(data, log_time=log_time_ns)

    def _channel(self, topic: str, schema: str, schema_data: bytes, encoding: str) -> Any:
        channel = foxglove.Channel(topic, schema=foxglove.Schema(
            name=schema, encoding="jsonschema", data=schema_data),
            message_encoding=encoding, context=self._context)
        self._channels[topic] = channel
        return channel

    def close(self) -> None:
        for channel in self._channels.values():
            channel.close()
        self.server.stop()


class LiveFeed:
    """Bus messages of a run (already validated) into a :class:`FoxgloveServer`.

    A clock gives every robot's pose, the scene (:class:`FoxgloveMirror`) and the
    errors; a message of a key the mirror does not show (``notes``, ``cmds``) is not
    decoded. While no client is subscribed, a clock is converted only the first
    time (so that its channels are advertised); events always are (a ``join``
    changes the formation).
    """

    def __init__(self, mirror: FoxgloveMirror, server: FoxgloveServer) -> None:
        self.mirror = mirror
        self.server = server
        self._seen: set[str] = set()
        self.fed = 0
        self.skipped = 0

    def feed(self, leaf: Sequence[str], data: bytes) -> None:
        if not self.mirror.shows(leaf):
            return
        key = "/".join(leaf)
        if not self.server.watching and leaf[0] == "clock" and key in self._seen:
            self.skipped += 1
            return
        self._seen.add(key)
        try:
            msg = decode(data)
        except CodecError:
            return
        t = float(msg.get("t", 0.0))
        out = self.mirror.convert(leaf, t, msg) + self.mirror.errors(leaf, t, msg)
        self.send(round(t * 1e9), out)
        self.fed += 1

    def send(self, log_time_ns: int, messages: Sequence[Fox]) -> None:
        """Already converted messages (the in-process run's log converts them once)."""
        self.server.log(log_time_ns, messages)
