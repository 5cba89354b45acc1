"""The viewer node: a Foxglove WebSocket server fed live from the bus.

The viewer is never on the lockstep's path. It declares no liveliness token, so
world neither waits for it nor reports it leaving, and nothing in the run
changes when it is there, slow or gone. It reads ``clock`` (which carries every
robot's pose: the router forwards one message a tick to it, not N + 1),
``path/*`` and ``event/*`` from zenoh **ring** channels polled in its own loop:
zenoh's receiving thread only stores a sample, and when the loop falls behind
the oldest samples are overwritten, so a slow viewer loses frames instead of
holding up its session and, through the router's blocking congestion control,
the publishers. It runs at a lower CPU priority than the recorder. Every payload
passes its key kind's decoder before it is shown; the conversion is the
recorder's (:class:`~swarm.logs.mirror.FoxgloveMirror`: every robot's pose and
the scene from the clock, as the log has them). A clock is shown at
most MAX_HZ times a second (wall time), the others only counted, which keeps a
view of a ``--rate max`` run cheap. At the end it prints what it read, left out
and served, how many ticks the ring lost, and its CPU time.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from typing import Any

from swarm.bus.messages import ClockMsg, Rejected, decode_for_key
from swarm.logs.live import FoxgloveServer, LiveFeed
from swarm.logs.mirror import FoxgloveMirror
from swarm.nodes.base import Node, NodeStopped
from swarm.nodes.recorder import QUIET_S, WORLD_GONE_S, world_gone
from swarm.process import deadline

#: Niceness increment of the viewer process (the recorder's is 5).
NICE = 10
#: Ring capacity per subscription (samples): a few seconds of a 20 Hz run.
RING = {"event": 256, "path": 16, "clock": 128}
#: A clock is shown at most this often (wall time): Foxglove draws at about the
#: display's rate, and at --rate max a run ticks at 300-1000 Hz.
MAX_HZ = 60.0
_IDLE_S = 0.01
#: How long stopping the Foxglove server may take before the process exits anyway (s).
STOP_DEADLINE_S = 3.0
#: Until it has the path, the viewer asks the planner for it this often (wall s).
PLAN_RETRY_S = 1.0
PLAN_TIMEOUT_S = 0.5


def run_viewer(node: Node, config_text: str, host: str, port: int) -> None:
    """Serve the run on ``host:port`` until it ends (or the node is stopped)."""
    with contextlib.suppress(OSError):
        os.nice(NICE)
    mirror = FoxgloveMirror.from_text(config_text)
    try:
        server = FoxgloveServer(host, port, name=f"swarm {node.keys.run}")
    except RuntimeError as exc:
        raise NodeStopped(f"cannot serve Foxglove on {host}:{port}: {exc}") from None
    print(f"swarm viewer: serving {node.keys.run} on {server.url}", file=sys.stderr, flush=True)
    feed = LiveFeed(mirror, server)
    stats = _Stats()
    try:
        _loop(node, feed, stats)
    finally:
        with deadline(STOP_DEADLINE_S, 0, "stopping the Foxglove server"):
            server.close()
        print(f"swarm viewer: {stats.report(feed)}", file=sys.stderr, flush=True)


class _Stats:
    def __init__(self) -> None:
        self.received = 0
        self.clocks = 0
        self.first_tick: int | None = None
        self.last_tick = -1
        self.capped = 0
        self.shown_at: dict[str, float] = {}

    def due(self, key: str) -> bool:
        """Whether ``key`` may be shown now (at most MAX_HZ per key, wall time); if so,
        it counts as shown."""
        now = time.monotonic()
        if now - self.shown_at.get(key, -math.inf) < 1.0 / MAX_HZ:
            self.capped += 1
            return False
        self.shown_at[key] = now
        return True

    def clock(self, tick: int) -> None:
        self.clocks += 1
        if self.first_tick is None:
            self.first_tick = tick
        self.last_tick = max(self.last_tick, tick)

    def report(self, feed: LiveFeed) -> str:
        span = 0 if self.first_tick is None else self.last_tick - self.first_tick + 1
        cpu = os.times()
        return (f"{self.received} messages read, {self.capped} left out (over "
                f"{MAX_HZ:g} Hz), {feed.fed} shown "
                f"({feed.server.sent} Foxglove messages), {feed.skipped} not converted "
                f"(no client subscribed); {self.clocks} of {span} ticks' clocks read "
                f"({span - self.clocks} lost to a full ring), last tick {self.last_tick}; "
                f"CPU {cpu.user + cpu.system:.2f} s")


def _subscribe(node: Node) -> list[tuple[str, Any]]:
    """Ring-channel subscribers, in the order the loop drains them (events first: a
    join changes the formation)."""
    keys = node.keys
    wanted = [("event", keys.event("*")), ("path", keys.path("*")), ("clock", keys.clock)]
    return [(kind, node.ring(key, RING[kind])) for kind, key in wanted]


def _fetch_path(node: Node, feed: LiveFeed, stats: _Stats) -> bool:
    """Ask the planner for the path (its put at the start may have come before this
    viewer did); whether it was shown."""
    for reply in node.session.get(node.keys.plan, timeout=PLAN_TIMEOUT_S):
        if reply.ok is not None and _show(node, feed, stats, node.keys.path("leader"),
                                          reply.ok.payload.to_bytes(), True):
            return True
    return False


def _loop(node: Node, feed: LiveFeed, stats: _Stats) -> None:
    subs = _subscribe(node)
    world = world_gone(node)
    done_at: float | None = None
    quiet_since = time.monotonic()
    path_asked, path_shown = -math.inf, False
    while True:
        if node.stop_reason is not None:
            raise NodeStopped(node.stop_reason, ok=True)
        got = 0
        for kind, sub in subs:
            while (sample := sub.try_recv()) is not None:
                got += 1
                stats.received += 1
                key = str(sample.key_expr)
                path_shown = path_shown or kind == "path"
                shown = kind != "clock" or stats.due(key)
                if _show(node, feed, stats, key, sample.payload.to_bytes(), shown) \
                        and done_at is None and kind == "event" and key.endswith("/event/done"):
                    done_at = time.monotonic()
        now = time.monotonic()
        if got:
            quiet_since = now
            continue
        if not path_shown and now - path_asked > PLAN_RETRY_S:
            path_asked, path_shown = now, _fetch_path(node, feed, stats)
        feed.server.resend_latched()
        if done_at is not None and now - quiet_since > QUIET_S and (
                world.is_set() or now - done_at > WORLD_GONE_S):
            return
        time.sleep(_IDLE_S)


def _show(node: Node, feed: LiveFeed, stats: _Stats, key: str, data: bytes,
          shown: bool) -> bool:
    """Validate one payload and serve it if ``shown``; whether it was valid."""
    leaf = node.keys.leaf(key)
    try:
        decoded = decode_for_key(leaf, data)
    except Rejected as exc:
        node.reject(exc)
        return False
    if isinstance(decoded, ClockMsg):
        stats.clock(decoded.tick)
    if shown:
        feed.feed(leaf, data)
    return True
