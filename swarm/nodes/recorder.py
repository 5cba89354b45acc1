"""The recorder node: every message of the run's key space into ``run.mcap``.

The recorder is off the lockstep's critical path: it reads its subscription's
FIFO channel from its own loop (no callback thread, no extra queue), runs at a
lower CPU priority so that on a loaded machine the controllers and world go
first, and catches up from the channel's backlog. It logs every payload that its key
kind's decoder accepts, and skips and counts the others (a log is read by
tools that trust it).

World puts every robot's pose of a tick in one ``poses`` message (one message a
tick on the bus, not one per robot); the recorder writes it as the log's
``pose/<robot>`` channels, each message the bytes world's per-robot message had
(:func:`~swarm.bus.codec.pose_msg_of_body`), so a log reads as before and equals
the in-process run's. ``pose/<robot>`` itself is not a key of the bus: a payload
put there is refused (:func:`~swarm.bus.messages.decode_for_key`).
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from pathlib import Path

from swarm.bus.codec import pose_msg_of_body
from swarm.bus.messages import PosesMsg, Rejected, decode_for_key
from swarm.logs.writer import Recording, RunLogWriter, write_run_metadata
from swarm.nodes.base import Node, NodeStopped

#: After ``event/done``, the recorder ends once world's token is gone (world leaves
#: after every controller has) and the bus has then been quiet this long (s); if
#: world never leaves, WORLD_GONE_S after ``done``. The quiet time is a margin, not
#: an order: a controller's last command reaches the recorder through the router,
#: while world may hear of that controller leaving over their direct link, and zenoh
#: orders messages per link only.
QUIET_S = 0.3
WORLD_GONE_S = 10.0
#: Niceness increment of the recorder process (0 to keep the priority).
NICE = 5
_IDLE_S = 0.002


def run_recorder(node: Node, out: Path, config_text: str, config_path: str, seed: int) -> None:
    with contextlib.suppress(OSError):
        os.nice(NICE)
    writer = RunLogWriter(out)
    try:
        write_run_metadata(writer, node.keys.run, config_path, seed, config_text)
        recording = Recording(writer, config_text)
        sub = node.channel(node.keys.all)
        world = world_gone(node)
        node.announce()
        done_at: float | None = None
        quiet_since = time.monotonic()
        while True:
            if node.stop_reason is not None:
                raise NodeStopped(node.stop_reason, ok=True)
            sample = sub.try_recv()
            if sample is None:
                now = time.monotonic()
                if done_at is not None and now - quiet_since > QUIET_S and (
                        world.is_set() or now - done_at > WORLD_GONE_S):
                    return
                time.sleep(_IDLE_S)
                continue
            quiet_since = time.monotonic()
            key, data = str(sample.key_expr), sample.payload.to_bytes()
            try:
                decoded = decode_for_key(node.keys.leaf(key), data)
            except Rejected as exc:  # logged only once checked: a bad payload is skipped
                node.reject(exc)
                continue
            if isinstance(decoded, PosesMsg):
                for robot, body in decoded.bodies.items():
                    recording.record(node.keys.pose(robot),
                                     pose_msg_of_body(decoded.tick, decoded.t, body), decoded.t)
                continue
            recording.record(key, data, getattr(decoded, "t", None))
            if done_at is None and key.endswith("/event/done"):
                done_at = quiet_since
    finally:
        writer.finish()


def world_gone(node: Node) -> threading.Event:
    """Set once world's liveliness token, seen before, is gone."""
    gone, seen = threading.Event(), threading.Event()

    def on_world(_key: str, alive: bool) -> None:
        if alive:
            seen.set()
        elif seen.is_set():
            gone.set()

    node.on_liveliness(node.keys.alive("world", "*"), on_world)
    return gone
