"""The recorder node: every message of the run into ``run.mcap``.

The recorder is off the lockstep's critical path: it reads its subscriptions'
FIFO channels from its own loop (no callback thread, no extra queue;
:class:`Streams`), runs at a lower CPU priority so that on a loaded machine the
controllers and world go first, and catches up from the channels' backlog. It
logs every payload that its key kind's decoder accepts, and skips and counts the
others (a log is read by tools that trust it).

The log holds one record a tick of each lockstep message, whatever the run's
size (:mod:`swarm.logs.layout`), the same bytes as the in-process run's log: the
clock, and world's ``poses`` (every robot's pose and note of the tick, one message)
as its ``notes`` record; and the commands
world relays (in that ``poses``, or on ``cmds`` when they do not fit there: a
controller's command crosses the bus once, to world; at
128 followers the router had relayed 128 commands a tick to the recorder, each
controller sent each command twice) regrouped into one ``cmds`` record a tick
(:mod:`swarm.logs.batches`). A command world refused is counted there, and not
logged.

The recorder takes no clock from the bus: it writes each tick's clock from world's
``poses`` of the tick (:func:`clock_of_poses`), which holds the same robots in the
same order at the same positions, made by world from the same poses; the clock's
bytes are those of world's clock. World's clock then goes to the controllers alone,
not also to the router for the recorder: at exp7 every process used less CPU (9 %
less in all), and the pools of 1,000 followers with the recorder ran at RTF
1.39–1.46 instead of 1.09–1.24 (docs/benchmarks.md).
"""

from __future__ import annotations

import contextlib
import math
import os
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swarm.bus.codec import clock_msg
from swarm.bus.messages import (
    ClockMsg,
    CmdsMsg,
    Event,
    PosesMsg,
    Rejected,
    StatePart,
    decode_clock,
    decode_cmd,
    decode_for_key,
    join_state,
)
from swarm.logs.batches import Batch, CommandBatches
from swarm.logs.layout import notes_of_poses
from swarm.logs.writer import Recording, RunLogWriter, write_run_metadata
from swarm.nodes.base import Node, NodeStopped
from swarm.nodes.reports import LatestReports

#: After ``event/done``, the recorder ends on world's last ``cmds`` (world puts it
#: after its drain, once the answers to the final clock are relayed: nothing of
#: world's comes after it, and every command of the log comes through world). If
#: world goes without it (killed), on a quiet bus: QUIET_S (s) without a message
#: once world's token is gone; if world never leaves, WORLD_GONE_S after ``done``.
#: After that cmds it waits, WORLD_GONE_S at most, for the controllers' snapshots of the
#: last snapshot tick (:class:`SnapshotWatch`: they come by the router, not through
#: world). What can still come after is only a node's last count of refused payloads
#: (result.json takes those from files).
QUIET_S = 0.3
WORLD_GONE_S = 10.0
#: When asked to stop (SIGTERM, Ctrl-C), the recorder goes on logging what comes
#: until its channels have been empty for STOP_QUIET_S, for STOP_DRAIN_S at most (s):
#: one behind the run (it runs niced) had dropped the messages it held or that were
#: on their way, a world's last events among them (test_resilience's parked joiner,
#: once in 17 loaded runs of the suite). Well within the launcher's TERM_GRACE_S, so
#: the file is always finished.
STOP_QUIET_S, STOP_DRAIN_S = 0.1, 1.0
#: A node's ``rejected/<node>`` reports are logged at most this often (wall s); in
#: between only its newest is kept (each supersedes the last), logged when due or as
#: the log ends (swarm.nodes.reports).
REPORT_EVERY_S = 1.0
#: Niceness increment of the recorder process (0 to keep the priority).
NICE = 5
#: How long the recorder sleeps when its channels are empty (s): 5 or 10 ms gave exp7
#: nothing beyond the noise (docs/benchmarks.md, measured decisions), and the shorter
#: wait keeps the backlog in its channels smaller.
_IDLE_S = 0.002


def run_recorder(node: Node, out: Path, config_text: str, config_path: str, seed: int,
                 fork: Mapping[str, str] | None = None,
                 prelude: Sequence[tuple[str, bytes]] = ()) -> None:
    """Log the run ``node`` is of into ``out`` until it is over, or the node is asked
    to stop (then what comes in the next moment too); the file is always finished. A
    fork's log gets ``fork`` as its metadata and the messages of ``prelude`` (key
    leaf, payload: the parent's path) first."""
    with contextlib.suppress(OSError):
        os.nice(NICE)
    writer = RunLogWriter(out)
    recorder: Recorder | None = None
    try:
        write_run_metadata(writer, node.keys.run, config_path, seed, config_text, fork)
        recording = Recording(writer, config_text)
        for leaf, data in prelude:
            recording.record(f"{node.keys.prefix}/{leaf}", data)
        recorder = Recorder(node, recording)
        node.give_up_without_world()
        recorder.run()
    finally:
        try:
            if recorder is not None:
                recorder.flush()
        finally:
            writer.finish()  # whatever happened, the log gets its summary


class Recorder:
    """The recorder's loop: each checked message goes to the handler of its kind
    (:meth:`on_poses`, :meth:`on_cmds`, :meth:`on_clock`, :meth:`on_other`), in the
    order :class:`Streams` gives them."""

    def __init__(self, node: Node, recording: Recording) -> None:
        self.node = node
        self.recording = recording
        self.batches = CommandBatches()
        self.streams = Streams(node)
        self.end: RunEnd | None = None  # once world's done is logged
        self.snapshots = SnapshotWatch()
        self._handlers: dict[type, Callable[[str, bytes, Any], bool]] = {
            PosesMsg: self.on_poses, CmdsMsg: self.on_cmds}

    def run(self) -> None:
        """Log until the log is whole (world's last ``cmds``, or :class:`RunEnd`'s rule),
        or until asked to stop and the channels are quiet (:func:`stopped_logging`)."""
        node, world = self.node, world_gone(self.node)
        node.announce()
        quiet_since = time.monotonic()
        asked_at: float | None = None  # when asked to stop: it logs what comes first
        while True:
            if asked_at is None and node.stop_reason is not None:
                asked_at = quiet_since = time.monotonic()
            item = self.streams.next()
            if asked_at is not None and stopped_logging(item is None, asked_at, quiet_since):
                # a signal's stop is no failure; giving up on a world that never came is
                raise NodeStopped(node.stop_reason or "stopped", ok=node.stop_ok)
            if item is None:
                if self.end is not None and self.end.complete(world.is_set(), quiet_since):
                    return
                time.sleep(_IDLE_S)
                continue
            quiet_since = time.monotonic()
            if self._handle(item):
                self._await_snapshots()
                return

    def _handle(self, item: Checked) -> bool:
        """Hand a checked message to the handler of its kind; True when the log is whole
        (world's last ``cmds``)."""
        key, data, decoded = item
        return self._handlers.get(type(decoded), self.on_other)(key, data, decoded)

    def _await_snapshots(self) -> None:
        """World's last ``cmds`` is in, but a controller's snapshot comes another way
        (controller, router, recorder: not through world), and one of the last
        snapshot tick could still be on its way (seen: state/leader of a run's last
        tick, lost once in a loaded suite). Log what comes until none the log must
        hold is missing (:class:`SnapshotWatch`), WORLD_GONE_S at most, or a stop."""
        deadline = time.monotonic() + WORLD_GONE_S
        while self.snapshots.missing() and time.monotonic() < deadline \
                and self.node.stop_reason is None:
            item = self.streams.next()
            if item is None:
                time.sleep(_IDLE_S)
                continue
            self._handle(item)

    def on_poses(self, key: str, data: bytes, poses: PosesMsg) -> bool:
        """World's ``poses``: the tick's clock (:func:`clock_of_poses`, :meth:`on_clock`),
        then its notes as the tick's ``notes`` record, then the commands world relays in
        it (as in a ``cmds`` world puts after it: :meth:`take_relay`)."""
        clock_data = clock_of_poses(poses)
        try:
            clock = decode_clock(clock_data)
        except Rejected as exc:  # a poses no clock can be made of (none of world's)
            self.node.reject(exc)
            return False
        self.on_clock(self.node.keys.clock, clock_data, clock)
        self.recording.record(self.node.keys.notes, notes_of_poses(poses), poses.t)
        self.take_relay(poses.cmds)
        return False

    def on_cmds(self, key: str, data: bytes, cmds: CmdsMsg) -> bool:
        """World's relay of the commands it took in, batched by tick; True when it is
        world's last (the log is whole)."""
        self.take_relay(cmds.cmds)
        return cmds.last and self.end is not None

    def take_relay(self, relayed: Sequence[tuple[str, bytes]]) -> None:
        """Commands world relays (robot, ``cmd/<robot>`` payload), each checked, into
        their ticks' batches."""
        for robot, cmd_data in relayed:
            try:
                cmd = decode_cmd(cmd_data, robot, math.inf, math.inf)
            except Rejected as exc:  # world's relay of a payload it took in
                self.node.reject(exc)
                continue
            self.batches.add(robot, cmd.tick, cmd.t, cmd_data)
            self.snapshots.answered(robot, cmd.tick)

    def on_clock(self, key: str, data: bytes, clock: ClockMsg) -> bool:
        """The clock, and the per-tick ``cmds`` batches it makes due."""
        self.recording.record(key, data, clock.t, {"tick": clock.tick, "poses": clock.poses})
        write_batches(self.recording, self.node,
                      self.batches.clock(clock.tick, clock.poses.ids))
        return False

    def on_other(self, key: str, data: bytes, decoded: object) -> bool:
        """Events, the path, reports: as they came; ``done`` starts the end's wait."""
        self.recording.record(key, data, getattr(decoded, "t", None))
        if isinstance(decoded, StatePart):
            self.snapshots.logged(decoded)
        if self.end is None and isinstance(decoded, Event) and decoded.kind == "done":
            self.end = RunEnd(time.monotonic())
        return False

    def flush(self) -> None:
        """What is held back as the log ends: the batches not yet due, the reports."""
        write_batches(self.recording, self.node, self.batches.rest())
        for key, data, decoded in self.streams.rest():
            self.recording.record(key, data, getattr(decoded, "t", None))


def stopped_logging(idle: bool, asked_at: float, quiet_since: float) -> bool:
    """Whether a recorder asked to stop at ``asked_at`` is done logging: its channels
    empty (``idle``) since ``quiet_since`` for STOP_QUIET_S, or STOP_DRAIN_S gone by
    (time.monotonic() s)."""
    now = time.monotonic()
    return now - asked_at > STOP_DRAIN_S or (idle and now - quiet_since > STOP_QUIET_S)


def clock_of_poses(poses: PosesMsg) -> bytes:
    """The clock of ``poses``' tick: the bytes of world's clock, which world makes from
    the same poses, in the same order, at the same time (``codec.clock_msg``)."""
    return clock_msg(poses.tick, poses.t,
                     {r: (p.x, p.y, p.theta) for r, p in poses.robots.items()})


def write_batches(recording: Recording, node: Node, due: list[Batch]) -> None:
    """Log the per-tick ``cmds`` messages that are due (:mod:`swarm.logs.batches`)."""
    for _tick, t, payload in due:
        recording.record(node.keys.cmds, payload, t)


#: A checked message: its key, its payload and what it decoded to.
Checked = tuple[str, bytes, object]


class Streams:
    """The recorder's subscriptions, each a FIFO channel of zenoh's (filled on
    zenoh's receiving thread, no Python there), read in the order world put them.

    ``poses`` and ``cmds`` (not the clock: :func:`clock_of_poses`), ``event/*``, and
    ``path/*`` and ``rejected/*``, which nothing depends on the order of. Not ``cmd/*``: world
    relays the commands it takes in (``cmds``), so that a controller's command
    crosses the bus once (a subscription of ``<run>/**`` would have the router ask
    every controller for them).

    ``state/*``: the snapshots, in parts; the parts of a snapshot are held until its
    last is in, then checked whole (:func:`~swarm.bus.messages.join_state`) and logged
    (:class:`StateParts`).

    The order that matters is an event's, a ``poses``' and a ``cmds``' among them (a
    ``join`` before the clock world put after it: the scene of that clock shows
    the joiner's slot, as in the in-process run; a tick's ``poses`` before the
    ``cmds`` world put after it). zenoh fills the channels in the order messages
    arrive, so a message world put before another is in its channel by the time the
    other is in its own: the channels are looked at latest-put first (``cmds``,
    ``poses``, events). World stamps each with the tick it is at, and within a tick
    puts its events (a ``join``, a collision) first, then ``poses``, then ``cmds``
    (after everything of tick k − 1): the next message is the one of the smallest
    (tick, that rank). Each channel's next message is checked as it is looked at, a
    bad one refused, counted and skipped.
    """

    def __init__(self, node: Node) -> None:
        keys = node.keys
        self._node = node
        self._cmds = node.channel(keys.cmds)
        self._poses = node.channel(keys.poses)
        self._events = node.channel(keys.event("*"))
        self._others = [node.channel(keys.path("*"))]
        self._states = node.channel(keys.state("*"))
        self._parts = StateParts()
        # rejected/*: the newest report of each node, logged at most every REPORT_EVERY_S
        self._reports = LatestReports(REPORT_EVERY_S)
        self._ready: list[Checked] = []
        node.on_message(keys.rejected("*"), self._on_report)
        #: the next message of cmds, poses and events (looked at in that order), if in
        self._next: list[Checked | None] = [None, None, None]

    def _on_report(self, key: str, data: bytes) -> None:
        """zenoh's thread: keep the newest report of its node (checked when logged)."""
        if not self._reports.put(key.rsplit("/", 1)[-1], key, data):
            self._check(key, data)  # over the size limit: refused and counted now

    def rest(self) -> list[Checked]:
        """The reports held back, checked, and the snapshots whose parts are in: logged
        as the log ends."""
        return [c for key, data in self._reports.take_all()
                if (c := self._check(key, data)) is not None] + self._take_states()

    def _take_states(self) -> list[Checked]:
        """The snapshots whose every part is in, their parts in order."""
        out: list[Checked] = []
        while (sample := self._states.try_recv()) is not None:
            item = self._check(str(sample.key_expr), sample.payload.to_bytes())
            if item is not None and isinstance(item[2], StatePart):
                out += self._parts.add(item, self._node.reject)
        return out

    def next(self) -> Checked | None:
        """The next message to log, None when none is in."""
        if not self._ready:
            self._ready = [c for key, data in self._reports.take_due()
                           if (c := self._check(key, data)) is not None]
        if not self._ready:
            self._ready = self._take_states()[::-1]
        if self._ready:
            return self._ready.pop()
        for channel in self._others:
            item = self._take(channel)
            if item is not None:
                return item
        waiting = self._next
        for rank, channel in enumerate((self._cmds, self._poses, self._events)):
            if waiting[rank] is None:
                waiting[rank] = self._take(channel)
        present = [(_tick(item), -rank, rank) for rank, item in enumerate(waiting)
                   if item is not None]
        if not present:
            return None
        rank = min(present)[2]
        item, waiting[rank] = waiting[rank], None
        return item

    def _take(self, channel: Any) -> Checked | None:
        while (sample := channel.try_recv()) is not None:
            item = self._check(str(sample.key_expr), sample.payload.to_bytes())
            if item is not None:
                return item
        return None

    def _check(self, key: str, data: bytes) -> Checked | None:
        """The payload decoded for its key, or None (refused and counted): a message is
        logged only once checked."""
        try:
            return key, data, decode_for_key(self._node.keys.leaf(key), data)
        except Rejected as exc:
            self._node.reject(exc)
            return None


class StateParts:
    """The parts of each owner's snapshot, held until the last one is in."""

    def __init__(self) -> None:
        self._held: dict[str, list[Checked]] = {}

    def add(self, item: Checked, reject: Callable[[Rejected], None]) -> list[Checked]:
        """Take one checked part; the snapshot's parts once it is whole and checked,
        else none. A part out of turn, or a snapshot that does not check whole, is
        refused (``reject``) and what was held of it dropped; a part 0 starts afresh."""
        part = item[2]
        assert isinstance(part, StatePart)
        held = self._held.pop(part.owner, [])
        key = f"state/{part.owner}"
        if part.part == 0:
            if held:
                reject(Rejected(key, "parts", f"{len(held)} parts of a snapshot came, "
                                              "then another began"))
            held = []
        elif not held or part.part != len(held) or \
                getattr(held[0][2], "tick", None) != part.tick:
            reject(Rejected(key, "part", f"part {part.part} of tick {part.tick} came "
                                         f"where part {len(held)} was due"))
            return []
        held.append(item)
        if len(held) < part.parts:
            self._held[part.owner] = held
            return []
        try:
            join_state([h[2] for h in held if isinstance(h[2], StatePart)])
        except Rejected as exc:
            reject(exc)
            return []
        return held


def _tick(item: Checked) -> int:
    tick = getattr(item[2], "tick", 0)
    return tick if type(tick) is int else 0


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


class SnapshotWatch:
    """The controllers' snapshots of the latest snapshot tick that the log still lacks,
    by ``swarm log verify``'s rule: a controller that has put a snapshot puts one at
    every snapshot tick it answers (a tick of world's own snapshot at which world took
    its command). Only the latest such tick is awaited: the race is the run's end. A
    controller's snapshot of a tick may be logged before world's of it (they come by
    different links): whole ones are kept by tick until world's passes them."""

    def __init__(self) -> None:
        self.snapshotting: set[str] = set()  # controllers that have put a snapshot
        self.tick: int | None = None  # the latest tick of world's snapshot logged
        self.expected: set[str] = set()  # controllers that answered it
        self.whole: dict[int, set[str]] = {}  # tick -> controllers logged whole at it

    def logged(self, part: StatePart) -> None:
        """A snapshot's part, logged (parts come in order, once all are in)."""
        if part.part != part.parts - 1:
            return
        if part.owner != "world":
            self.snapshotting.add(part.owner)
            if self.tick is None or part.tick >= self.tick:
                self.whole.setdefault(part.tick, set()).add(part.owner)
        elif self.tick is None or part.tick > self.tick:
            self.tick, self.expected = part.tick, set()
            self.whole = {t: owners for t, owners in self.whole.items() if t >= part.tick}

    def answered(self, robot: str, tick: int) -> None:
        """World took ``robot``'s command of ``tick`` (its relay)."""
        if tick == self.tick:
            self.expected.add(robot)

    def missing(self) -> set[str]:
        """The controllers whose snapshot of the latest snapshot tick is not logged."""
        if self.tick is None:
            return set()
        return (self.expected & self.snapshotting) - self.whole.get(self.tick, set())


@dataclass(frozen=True)
class RunEnd:
    """What the recorder waits for after ``done`` (seen at ``done_at``, monotonic s)
    when world's last ``cmds`` does not come: see QUIET_S."""

    done_at: float

    def complete(self, world_gone: bool, quiet_since: float) -> bool:
        """Whether to end without world's last ``cmds``: world gone and a quiet bus,
        or WORLD_GONE_S since ``done``."""
        now = time.monotonic()
        if now - self.done_at > WORLD_GONE_S:
            return True
        return world_gone and now - quiet_since > QUIET_S
