"""The viewer node: a Foxglove WebSocket server fed live from the bus.

The viewer is never on the lockstep's path. It declares no liveliness token, so
world neither waits for it nor reports it leaving, and nothing in the run
changes when it is there, slow or gone. It reads ``clock``, ``pose/*``,
``path/*`` and ``event/*`` (not the commands) from zenoh **ring** channels
polled in its own loop: zenoh's receiving thread only stores a sample, and when
the loop falls behind the oldest samples are overwritten, so a slow viewer
loses frames instead of holding up its session and, through the router's
blocking congestion control, the publishers. It runs at a lower CPU priority
than the recorder. Every payload passes its key kind's decoder before it is
shown; the conversion is the recorder's (:class:`~swarm.logs.mirror.FoxgloveMirror`).
At the end it prints what it served and how many ticks it skipped.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from typing import Any

from swarm.bus.messages import ClockMsg, Rejected, decode_for_key
from swarm.logs.live import FoxgloveServer, LiveFeed
from swarm.logs.mirror import FoxgloveMirror
from swarm.nodes.base import Node, NodeStopped
from swarm.nodes.recorder import QUIET_S, WORLD_GONE_S, world_gone

#: Niceness increment of the viewer process (the recorder's is 5).
NICE = 10
#: Ring capacity per subscription (samples): a few seconds of a 20 Hz run.
RING = {"event": 256, "path": 16, "pose": 1024, "clock": 128}
_IDLE_S = 0.005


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
        server.close()
        print(f"swarm viewer: {stats.report(feed)}", file=sys.stderr, flush=True)


class _Stats:
    def __init__(self) -> None:
        self.received = 0
        self.clocks = 0
        self.first_tick: int | None = None
        self.last_tick = -1

    def clock(self, tick: int) -> None:
        self.clocks += 1
        if self.first_tick is None:
            self.first_tick = tick
        self.last_tick = max(self.last_tick, tick)

    def report(self, feed: LiveFeed) -> str:
        span = 0 if self.first_tick is None else self.last_tick - self.first_tick + 1
        return (f"{self.received} messages read, {feed.fed} shown "
                f"({feed.server.sent} Foxglove messages), {feed.skipped} not converted "
                f"(no client subscribed); {self.clocks} of {span} ticks' clocks read "
                f"({span - self.clocks} lost to a full ring)")


def _subscribe(node: Node) -> list[tuple[str, Any]]:
    """Ring-channel subscribers, in the order the loop drains them (events first: a
    join changes the formation)."""
    keys = node.keys
    wanted = [("event", keys.event("*")), ("path", keys.path("*")), ("pose", keys.pose("*")),
              ("clock", keys.clock)]
    return [(kind, node.ring(key, RING[kind])) for kind, key in wanted]


def _loop(node: Node, feed: LiveFeed, stats: _Stats) -> None:
    subs = _subscribe(node)
    world = world_gone(node)
    done_at: float | None = None
    quiet_since = time.monotonic()
    while True:
        if node.stop_reason is not None:
            raise NodeStopped(node.stop_reason, ok=True)
        got = 0
        for kind, sub in subs:
            while (sample := sub.try_recv()) is not None:
                got += 1
                if _show(node, feed, stats, str(sample.key_expr), sample.payload.to_bytes()) \
                        and kind == "event" and done_at is None \
                        and str(sample.key_expr).endswith("/event/done"):
                    done_at = time.monotonic()
        now = time.monotonic()
        if got:
            quiet_since = now
            continue
        feed.server.resend_latched()
        if done_at is not None and now - quiet_since > QUIET_S and (
                world.is_set() or now - done_at > WORLD_GONE_S):
            return
        time.sleep(_IDLE_S)


def _show(node: Node, feed: LiveFeed, stats: _Stats, key: str, data: bytes) -> bool:
    """Validate one payload and serve it; whether it was valid."""
    stats.received += 1
    leaf = node.keys.leaf(key)
    try:
        decoded = decode_for_key(leaf, data)
    except Rejected as exc:
        node.reject(exc)
        return False
    if isinstance(decoded, ClockMsg):
        stats.clock(decoded.tick)
    feed.feed(leaf, data)
    return True

