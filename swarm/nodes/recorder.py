"""The recorder node: every message of the run into ``run.mcap``.

The recorder is off the lockstep's critical path: its subscriptions feed one
bounded queue (:class:`Inbox`, in the order zenoh delivers them), which it reads
from its own loop; it runs at a lower CPU priority so that on a loaded machine
the controllers and world go first, and catches up from the queue's backlog. It
logs every payload that its key kind's decoder accepts, and skips and counts the
others (a log is read by tools that trust it).

World puts every robot's pose of a tick in one ``poses`` message (one message a
tick on the bus, not one per robot); the recorder writes it as the log's
``pose/<robot>`` channels, each message the bytes world's per-robot message had
(:func:`~swarm.bus.codec.pose_msg_of_body`), so a log reads as before and equals
the in-process run's. ``pose/<robot>`` itself is not a key of the bus: a payload
put there is refused (:func:`~swarm.bus.messages.decode_for_key`). In the same
way world relays the commands it takes in, one ``cmds`` message a tick, and the
recorder writes each as the ``cmd/<robot>`` message it was: a controller's command
crosses the bus once, to world (at 128 followers the router had relayed 128
commands a tick to the recorder, each controller sent each command twice). A
command world refused is counted there, and not logged.
"""

from __future__ import annotations

import contextlib
import math
import os
import queue
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from swarm.bus.codec import pose_msg_of_body
from swarm.bus.keys import Keys
from swarm.bus.messages import (
    ClockMsg,
    CmdsMsg,
    Event,
    PosesMsg,
    Rejected,
    decode_cmd,
    decode_for_key,
)
from swarm.logs.writer import Recording, RunLogWriter, write_run_metadata
from swarm.nodes.base import Node, NodeStopped

#: After ``event/done``, the recorder ends on world's last ``cmds`` (world puts it
#: after its drain, once the answers to the final clock are relayed: nothing of
#: world's comes after it, and every command of the log comes through world). If
#: world goes without it (killed), on a quiet bus: QUIET_S (s) without a message
#: once world's token is gone; if world never leaves, WORLD_GONE_S after ``done``.
#: What can still come after is only a node's last count of refused payloads
#: (result.json takes those from files).
QUIET_S = 0.3
WORLD_GONE_S = 10.0
#: Niceness increment of the recorder process (0 to keep the priority).
NICE = 5
_IDLE_S = 0.002
#: Messages the recorder's inbox holds before it holds zenoh's thread up.
INBOX_CAPACITY = 4096


def run_recorder(node: Node, out: Path, config_text: str, config_path: str, seed: int) -> None:
    with contextlib.suppress(OSError):
        os.nice(NICE)
    writer = RunLogWriter(out)
    inbox = Inbox()
    try:
        write_run_metadata(writer, node.keys.run, config_path, seed, config_text)
        recording = Recording(writer, config_text)
        for key in logged_keys(node.keys):
            node.on_message(key, inbox.put, in_order=True)
        present = watch_presence(node)
        node.announce()
        end: RunEnd | None = None
        quiet_since = time.monotonic()
        while True:
            if node.stop_reason is not None:
                raise NodeStopped(node.stop_reason, ok=True)
            item = inbox.get(_IDLE_S)
            if item is None:
                if end is not None and end.complete(present, quiet_since):
                    return
                continue
            quiet_since = time.monotonic()
            key, data = item
            leaf = node.keys.leaf(key)
            try:
                decoded = decode_for_key(leaf, data)
            except Rejected as exc:  # logged only once checked: a bad payload is skipped
                node.reject(exc)
                continue
            if isinstance(decoded, PosesMsg):  # checked: the mirror reads x, y, theta
                for robot, body in decoded.bodies.items():
                    recording.record(node.keys.pose(robot),
                                     pose_msg_of_body(decoded.tick, decoded.t, body),
                                     decoded.t, body)
            elif isinstance(decoded, CmdsMsg):
                for robot, cmd_data in decoded.cmds:
                    try:
                        cmd = decode_cmd(cmd_data, robot, math.inf, math.inf)
                    except Rejected as exc:  # world's relay of a payload it took in
                        node.reject(exc)
                        continue
                    recording.record(node.keys.cmd(robot), cmd_data, cmd.t)
                if decoded.last and end is not None:
                    return  # world's last: the log is whole
            elif isinstance(decoded, ClockMsg):
                recording.record(key, data, decoded.t,
                                 {"tick": decoded.tick, "poses": decoded.poses})
            else:
                recording.record(key, data, getattr(decoded, "t", None))
                if end is None and isinstance(decoded, Event) and decoded.kind == "done":
                    end = RunEnd(time.monotonic())
    finally:
        inbox.close()
        writer.finish()


def logged_keys(keys: Keys) -> tuple[str, ...]:
    """What the recorder subscribes to: the run's one-chunk keys (``clock``, ``poses``,
    ``cmds``; a payload on another, e.g. a query's key, is refused and counted) and
    ``path/*``, ``event/*``, ``rejected/*``. Not ``cmd/*``: world relays the commands
    it takes in (``cmds``), so that a controller's command crosses the bus once (a
    subscription of ``<run>/**`` would have the router ask every controller for them)."""
    return (f"{keys.prefix}/*", keys.path("*"), keys.event("*"), keys.rejected("*"))


class Inbox:
    """Every subscription of the recorder in one queue, in the order zenoh received
    them (``Node.on_message(in_order=True)``: an ``event/join`` before the clock
    world put after it, so the scene of that clock shows the joiner's slot, as in
    the in-process run; with a thread per subscriber the clock came first). Bounded:
    when it is full, zenoh's thread waits (back-pressure, as a FIFO channel of
    zenoh's does), until the recorder has ended."""

    def __init__(self, capacity: int = INBOX_CAPACITY) -> None:
        self._queue: queue.Queue[tuple[str, bytes]] = queue.Queue(capacity)
        self._closed = False

    def put(self, key: str, data: bytes) -> None:
        """From zenoh's thread: one message."""
        while not self._closed:
            try:
                self._queue.put((key, data), timeout=0.1)
                return
            except queue.Full:
                continue

    def get(self, timeout: float) -> tuple[str, bytes] | None:
        """The next message, waiting up to ``timeout`` s; None if none came."""
        try:
            return self._queue.get(timeout=timeout)
        except queue.Empty:
            return None

    def close(self) -> None:
        """Nobody reads any more: a thread waiting to put gives up."""
        self._closed = True


class Presence:
    """Who is there, from the run's liveliness tokens: the controllers now, and
    whether world, seen before, is gone (updated from zenoh's thread)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._controllers: set[str] = set()
        self._world_seen = False
        self._world_gone = False

    def update(self, role: str, robot: str, alive: bool) -> None:
        with self._lock:
            if role in ("leader", "follower"):
                if alive:
                    self._controllers.add(robot)
                else:
                    self._controllers.discard(robot)
            elif role == "world":
                if alive:
                    self._world_seen = True
                elif self._world_seen:
                    self._world_gone = True

    def controllers(self) -> frozenset[str]:
        """The robots whose controllers' tokens are up now."""
        with self._lock:
            return frozenset(self._controllers)

    @property
    def world_gone(self) -> bool:
        with self._lock:
            return self._world_gone


def watch_presence(node: Node) -> Presence:
    """A :class:`Presence` kept up to date from ``alive/<role>/<robot>`` tokens."""
    present = Presence()

    def on_token(key: str, alive: bool) -> None:
        parts = node.keys.leaf(key)
        if len(parts) == 3:
            present.update(parts[1], parts[2], alive)

    node.on_liveliness(node.keys.alive_all, on_token)
    return present


@dataclass(frozen=True)
class RunEnd:
    """What the recorder waits for after ``done`` (seen at ``done_at``, monotonic s)
    when world's last ``cmds`` does not come: see QUIET_S."""

    done_at: float

    def complete(self, present: Presence, quiet_since: float) -> bool:
        """Whether to end without world's last ``cmds``: world gone and a quiet bus,
        or WORLD_GONE_S since ``done``."""
        now = time.monotonic()
        if now - self.done_at > WORLD_GONE_S:
            return True
        return present.world_gone and now - quiet_since > QUIET_S
