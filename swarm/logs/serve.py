"""``swarm log serve FILE``: a recorded run on Foxglove's WebSocket server, at R x real time.

It plays the file's Foxglove channels (``/foxglove/*``) as recorded, byte for
byte at their log times, and the live viewer's ``/swarm/errors/<robot>``,
derived from the recorded clocks by the same code (:mod:`swarm.logs.mirror`),
so a file looks in Foxglove as its run did live.

Foxglove's SDK (0.30) has playback control: a server started with the file's
time range (``playback_time_range``) advertises it, Foxglove shows a timeline,
and its play, pause, speed and seek requests reach :meth:`Player.control`, which
answers with the new ``PlaybackState``. Playback starts when the first client
subscribes; at the end it stops (a seek plays again), or with ``loop`` starts
over. Reading goes through the file's chunk index from the seek time on, so a
seek costs one index look-up, not a scan.
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

from swarm.bus.codec import CodecError, decode
from swarm.logs.layout import bus_payload_of
from swarm.logs.live import DEFAULT_HOST, DEFAULT_PORT, FoxgloveServer
from swarm.logs.mirror import ERRORS_TOPIC, FoxgloveMirror
from swarm.logs.reader import RunLog
from swarm.process import deadline

#: The loop sleeps at most this long at a time, to stay responsive (s).
MAX_SLEEP_S = 0.1
#: How long stopping the Foxglove server may take before the process exits anyway (s).
STOP_DEADLINE_S = 3.0
MIN_SPEED = 0.01


@dataclass
class _Anchor:
    """Wall time ``wall_s`` plays log time ``log_ns``, at ``speed`` x real time."""

    wall_s: float
    log_ns: int
    speed: float

    def due(self, log_ns: int) -> float:
        return self.wall_s + (log_ns - self.log_ns) / 1e9 / self.speed


class Player:
    """A file's messages in log-time order, paced, with play/pause/speed/seek.

    Every method runs under :attr:`lock` (the SDK calls :meth:`control` from its own
    thread).
    """

    def __init__(self, path: Path, rate: float, loop: bool = False) -> None:
        from foxglove.websocket import PlaybackStatus

        self._status = PlaybackStatus
        self.lock = threading.Lock()
        self._fh = open(path, "rb")  # noqa: SIM115 - closed in close()
        self._reader = make_reader(self._fh, validate_crcs=True)  # a garbled chunk stops it
        summary = self._reader.get_summary()
        if summary is None or summary.statistics is None:
            self._fh.close()
            raise ValueError(f"{path}: no summary (a truncated log?); "
                             "`swarm log recover` makes a playable copy")
        stats = summary.statistics
        self.range_ns = (stats.message_start_time, stats.message_end_time)
        self._summary = summary
        topics = sorted(ch.topic for ch in summary.channels.values()
                        if ch.topic.startswith("/foxglove/"))
        clocks = [ch.topic for ch in summary.channels.values()
                  if ch.topic.startswith("swarm/") and ch.topic.endswith("/clock")]
        self.mirror = _mirror_of(path)
        self.topics = topics + (clocks[:1] if self.mirror is not None else [])
        self.speed = max(rate, MIN_SPEED)
        self.loop = loop
        self.status = PlaybackStatus.Paused
        self.started = False
        self._reset(self.range_ns[0])

    def advertise(self, server: FoxgloveServer) -> None:
        """Declare every channel the file will play, so that a client can subscribe
        before the first message (playback waits for a subscription)."""
        s = self._summary
        for ch in s.channels.values():
            if ch.topic.startswith("/foxglove/") and ch.schema_id in s.schemas:
                schema = s.schemas[ch.schema_id]
                server.declare(ch.topic, schema.name, schema.data, ch.message_encoding)
        if self.mirror is not None:
            for robot in ["leader", *self.mirror.slots]:
                server.declare(ERRORS_TOPIC + robot, "swarm.RobotErrors")

    def _reset(self, log_ns: int) -> None:
        self._messages = self._reader.iter_messages(topics=self.topics, starting_at=log_ns,
                                                    log_time_order=True)
        self._pending: Any = None
        self._anchor: _Anchor | None = None
        self.position_ns = log_ns

    def close(self) -> None:
        self._fh.close()

    def state(self, did_seek: bool = False, request_id: str | None = None) -> Any:
        from foxglove.websocket import PlaybackState

        return PlaybackState(status=self.status, current_time=self.position_ns,
                             playback_speed=self.speed, did_seek=did_seek,
                             request_id=request_id)

    def play(self) -> None:
        if self.status != self._status.Ended:
            self.status, self.started, self._anchor = self._status.Playing, True, None

    def control(self, request: Any) -> Any:
        """A client's play/pause/speed/seek request; the state it leads to."""
        from foxglove.websocket import PlaybackCommand

        with self.lock:
            seek = request.seek_time
            if seek is not None:
                self._reset(max(self.range_ns[0], min(int(seek), self.range_ns[1])))
                if self.status == self._status.Ended:
                    self.status = self._status.Paused
            if request.playback_speed >= MIN_SPEED:
                self.speed, self._anchor = float(request.playback_speed), None
            if request.playback_command == PlaybackCommand.Play:
                self.play()
            elif request.playback_command == PlaybackCommand.Pause:
                self.status, self.started = self._status.Paused, True
            return self.state(seek is not None, request.request_id)

    def step(self, server: FoxgloveServer) -> tuple[float, Any]:
        """Send the next message if it is due: (wall s to wait before the next step,
        a playback state to broadcast or None)."""
        if self.status != self._status.Playing:
            return MAX_SLEEP_S, None
        if self._pending is None:
            self._pending = next(self._messages, None)
            if self._pending is None:
                return 0.0, self._ended()
        schema, channel, message = self._pending
        now = time.monotonic()
        if self._anchor is None:
            self._anchor = _Anchor(now, message.log_time, self.speed)
        wait = self._anchor.due(message.log_time) - now
        if wait > 0:
            return min(wait, MAX_SLEEP_S), None
        self._pending = None
        self.position_ns = message.log_time
        if channel.topic.startswith("/foxglove/"):
            server.log_recorded(message.log_time, channel.topic, schema.name, schema.data,
                                channel.message_encoding, message.data)
        elif self.mirror is not None:
            try:
                msg = decode(bus_payload_of(channel.topic, message.data))
            except CodecError:
                return 0.0, None
            t = float(msg.get("t", 0.0))
            server.log(message.log_time, self.mirror.errors(["clock"], t, msg))
        return 0.0, None

    def _ended(self) -> Any:
        if self.loop:
            self._reset(self.range_ns[0])
            return self.state(did_seek=True)
        self.status, self.position_ns = self._status.Ended, self.range_ns[1]
        return self.state()


def _mirror_of(path: Path) -> FoxgloveMirror | None:
    """The errors' converter, from the file's config and joins (None without a config)."""
    with RunLog(path) as log:
        cfg = log.config()
        if cfg is None:
            return None
        mirror = FoxgloveMirror(cfg)
        mirror.slots.update(log.slots(cfg))
    return mirror


def serve_log(path: Path, rate: float = 1.0, host: str = DEFAULT_HOST,
              port: int = DEFAULT_PORT, loop: bool = False) -> int:
    """Serve ``path`` until interrupted (Ctrl-C ends it normally); the exit code."""
    player = Player(path, rate, loop)
    try:
        server = FoxgloveServer(host, port, name=f"swarm log {path.name}",
                                playback_range_ns=player.range_ns, on_playback=player.control)
    except RuntimeError:
        player.close()
        raise
    player.advertise(server)
    print(f"swarm log serve: {path} at {rate:g}x on {server.url}; Ctrl-C stops",
          file=sys.stderr, flush=True)
    try:
        _play(player, server)
    except KeyboardInterrupt:
        pass
    finally:
        with deadline(STOP_DEADLINE_S, 0, "stopping the Foxglove server"):
            server.close()
        player.close()
    return 0


def _play(player: Player, server: FoxgloveServer) -> None:
    while True:
        with player.lock:
            if not player.started and server.listener.first_subscription.is_set():
                player.play()
                state: Any = player.state()
                wait = 0.0
            else:
                wait, state = player.step(server)
        if state is not None:
            server.server.broadcast_playback_state(state)
        if wait > 0:
            time.sleep(wait)
