"""``swarm log verify FILE``: does the log hold every message world put, once each?

World says in ``event/done`` how many messages it put on each key of the log
(``counts``: ``clock``, ``poses``, ``cmd/<robot>`` it took in, ``event/<kind>``,
``state/world``; :class:`~swarm.model.lockstep.Lockstep`). The log is checked
against that and against the lockstep's own rules, in this order, and the first
message missing (or logged twice) is named:

1. a clock for every tick from the log's first (0, or a fork's tick) to ``done``'s,
   once each, as many as world put;
2. every robot of a tick's clock has its pose of that tick, once: in a log of layout
   2 (:mod:`swarm.logs.layout`) the tick's ``notes`` record, once (the positions are
   the clock's); in one of layout 1 its ``pose/<robot>``, or its entry of the tick's
   ``poses`` in a log kept per tick;
3. every event, as many of each kind as world put;
4. every command world waited for: that of each robot it drove at tick k (its pose
   of k + 1 not parked, no ``rejoin`` of it at k), for every tick, the last one too
   (every controller answers the last clock), once each; and at least as many
   of each robot's commands before the last tick as world took in;
5. at every snapshot tick, world's snapshot whole (every part once) and the
   snapshot of every controller that answered that clock (of those that put
   snapshots at all: a controller of someone else's may put none), and as many
   parts of world's as it put.

A fork's log starts at its tick (its ``fork`` metadata); what world had put before
it is in its first snapshot's ``counts``, and is taken off ``done``'s.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarm.bus.messages import (
    DoneEvent,
    Rejected,
    StatePart,
    decode_clock,
    decode_cmd,
    decode_cmds,
    decode_done,
    decode_event,
    decode_notes,
    decode_pose,
    decode_poses,
    decode_state_part,
    join_state,
)
from swarm.config import to_scenario
from swarm.logs.layout import log_layout
from swarm.logs.reader import RunLog


class Unverifiable(ValueError):
    """A log that cannot be checked at all (one line: why)."""


@dataclass
class Held:
    """What the log holds, by kind, as read."""

    clocks: Counter[int] = field(default_factory=Counter)
    ids: dict[int, tuple[str, ...]] = field(default_factory=dict)  # tick -> its clock's ids
    poses: Counter[tuple[int, str]] = field(default_factory=Counter)
    parked: set[tuple[int, str]] = field(default_factory=set)  # (tick, robot): note parked
    pose_messages: Counter[int] = field(default_factory=Counter)  # tick -> world's poses
    notes: Counter[int] = field(default_factory=Counter)  # tick -> its notes (layout 2)
    cmds: Counter[tuple[str, int]] = field(default_factory=Counter)
    events: Counter[str] = field(default_factory=Counter)
    rejoins: set[tuple[int, str]] = field(default_factory=set)
    parts: dict[tuple[str, int], list[StatePart]] = field(default_factory=dict)
    done: DoneEvent | None = None
    broken: str | None = None  # the first payload no decoder took


@dataclass(frozen=True)
class Verdict:
    """The check's outcome: ``missing`` is the first problem (None: the log is whole)."""

    missing: str | None
    first_tick: int
    last_tick: int
    robots: int
    messages: int


def verify(path: Path) -> Verdict:
    """Check the log at ``path`` (module docstring); an :class:`Unverifiable` if it is
    no run log or its ``done`` has no counts."""
    with RunLog(path) as log:
        meta = log.metadata()
        run = meta.get("swarm", {}).get("run")
        if not run:
            raise Unverifiable("no swarm metadata: not a run log of swarm")
        cfg = log.config()
        every = 0 if cfg is None else to_scenario(cfg).snapshot_every_ticks
        held = Held()
        count = 0
        for m in log.messages():
            if m.topic.startswith(f"swarm/{run}/"):
                count += 1
                _take(held, m.topic[len(run) + 7:], m.data)
    fork = meta.get("fork", {})
    first = int(fork["tick"]) if "tick" in fork else 0
    if held.done is None:
        last = max(held.clocks, default=-1)
        return Verdict(f"event/done: not in the log (it stops at tick {last}: a run "
                       "stopped, or a recorder killed)", first, last, 0, count)
    if held.done.counts is None:
        raise Unverifiable("its event/done has no counts (a log of a swarm before them)")
    layout = max(log_layout(meta), 2 if held.notes else 1)  # notes: layout 2's alone
    check = _Check(held, first, held.done.tick, every, _base(held, first, "tick" in fork),
                   layout)
    missing = held.broken or check.run()
    robots = {r for ids in held.ids.values() for r in ids}
    return Verdict(missing, first, held.done.tick, len(robots), count)


def _take(held: Held, leaf: str, data: bytes) -> None:
    """One message of the run (its key after the prefix), into ``held``."""
    kind, _, rest = leaf.partition("/")
    try:
        if leaf == "clock":
            clock = decode_clock(data)
            held.clocks[clock.tick] += 1
            held.ids[clock.tick] = tuple(clock.poses)
        elif kind == "pose":
            pose = decode_pose(data, rest)
            _pose(held, pose.tick, rest, pose.parked)
        elif leaf == "notes":
            notes = decode_notes(data)
            held.notes[notes.tick] += 1
            held.parked.update((notes.tick, r) for r, n in notes.notes.items() if n.parked)
        elif leaf == "poses":
            poses = decode_poses(data)
            held.pose_messages[poses.tick] += 1
            for robot, p in poses.robots.items():
                _pose(held, poses.tick, robot, p.parked)
        elif kind == "cmd":
            held.cmds[(rest, decode_cmd(data, rest, float("inf"), float("inf")).tick)] += 1
        elif leaf == "cmds":
            for robot, payload in decode_cmds(data).cmds:
                held.cmds[(robot, decode_cmd(payload, robot, float("inf"),
                                             float("inf")).tick)] += 1
        elif kind == "event":
            _event(held, rest, data)
        elif kind == "state":
            part = decode_state_part(data, rest)
            held.parts.setdefault((rest, part.tick), []).append(part)
    except Rejected as exc:
        if held.broken is None:
            held.broken = f"{leaf}: a message no decoder takes ({exc})"


def _pose(held: Held, tick: int, robot: str, parked: bool) -> None:
    held.poses[(tick, robot)] += 1
    if parked:
        held.parked.add((tick, robot))


def _event(held: Held, kind: str, data: bytes) -> None:
    if kind == "done":
        done = decode_done(data)
        if held.done is not None:
            held.events["done"] += 1
        held.done = done
        held.events["done"] += 1
        return
    event = decode_event(data, kind)
    held.events[kind] += 1
    robot = event.body.get("robot")
    if kind == "rejoin" and isinstance(robot, str):
        held.rejoins.add((event.tick, robot))


def _base(held: Held, first: int, forked: bool) -> dict[str, int]:
    """What world had put before the log's first tick: a fork's first snapshot's counts
    (a fork at tick 0 too: its parent put ``event/start``); nothing for a log that is
    no fork."""
    if not forked:
        return {}
    parts = held.parts.get(("world", first))
    if not parts:
        raise Unverifiable(f"a fork's log (from tick {first}) without world's snapshot of "
                           "that tick: what came before it is not known")
    try:
        state = join_state(sorted(parts, key=lambda p: p.part)).state
        return {str(k): int(n) for k, n in state["counts"]}
    except (Rejected, KeyError, TypeError, ValueError) as exc:
        raise Unverifiable(f"world's snapshot of tick {first} is broken ({exc})") from None


@dataclass
class _Check:
    held: Held
    first: int
    last: int
    every: int
    base: dict[str, int]
    layout: int = 1  # the log's layout (swarm.logs.layout)

    def expected(self, key: str) -> int:
        counts = self.held.done.counts if self.held.done else None
        return (counts or {}).get(key, 0) - self.base.get(key, 0)

    def run(self) -> str | None:
        for step in (self.clocks, self.poses, self.events, self.commands, self.snapshots):
            missing = step()
            if missing is not None:
                return missing
        return None

    def clocks(self) -> str | None:
        got = self.held.clocks
        for tick in range(self.first, self.last + 1):
            if got[tick] != 1:
                return f"clock of tick {tick}: " + ("missing" if not got[tick] else
                                                    f"logged {got[tick]} times")
        extra = sorted(k for k in got if not self.first <= k <= self.last)
        if extra:
            return f"clock of tick {extra[0]}: outside the run's ticks {self.first}..{self.last}"
        return _compare("clock", sum(got.values()), self.expected("clock"))

    def poses(self) -> str | None:
        h = self.held
        if self.layout >= 2:
            return self.notes()
        for tick in range(self.first, self.last + 1):
            for robot in h.ids.get(tick, ()):
                n = h.poses[(tick, robot)]
                if n != 1:
                    return f"pose/{robot} of tick {tick}: " + ("missing" if not n else
                                                              f"logged {n} times")
        if h.pose_messages:
            return _compare("poses", sum(h.pose_messages.values()), self.expected("poses"))
        ticks = len({t for t, _r in h.poses})
        return _compare("poses", ticks, self.expected("poses"))

    def notes(self) -> str | None:
        """A log of layout 2 or 3: every tick's ``notes`` record once (the clock of the tick
        holds every robot's position, each robot's note is in its ``notes``)."""
        got = self.held.notes
        for tick in range(self.first, self.last + 1):
            if got[tick] != 1:
                return f"notes of tick {tick}: " + ("missing" if not got[tick] else
                                                    f"logged {got[tick]} times")
        extra = sorted(k for k in got if not self.first <= k <= self.last)
        if extra:
            return f"notes of tick {extra[0]}: outside the run's ticks {self.first}..{self.last}"
        return _compare("poses", sum(got.values()), self.expected("poses"))

    def events(self) -> str | None:
        counts = self.held.done.counts if self.held.done else None
        kinds = sorted({k[6:] for k in counts or {} if k.startswith("event/")} |
                       set(self.held.events))
        for kind in kinds:
            missing = _compare(f"event/{kind}", self.held.events[kind],
                               self.expected(f"event/{kind}"))
            if missing is not None:
                return missing
        return None

    def commands(self) -> str | None:
        h = self.held
        twice = sorted((t, r) for (r, t), n in h.cmds.items() if n > 1)
        if twice:
            tick, robot = twice[0]
            return f"cmd/{robot} of tick {tick}: logged {h.cmds[(robot, tick)]} times"
        for tick in range(self.first, self.last + 1):
            after = min(tick + 1, self.last)
            for robot in h.ids.get(tick, ()):
                if (after, robot) in h.parked or (tick, robot) in h.rejoins:
                    continue
                if not h.cmds[(robot, tick)]:
                    return f"cmd/{robot} of tick {tick}: missing"
        before: Counter[str] = Counter(r for (r, t) in h.cmds if t < self.last)
        robots = sorted({r for r, _t in h.cmds} | {k[4:] for k in self._count_keys("cmd/")})
        for robot in robots:
            want = self.expected(f"cmd/{robot}")
            if before[robot] < want:
                return (f"cmd/{robot}: {before[robot]} before tick {self.last} in the log, "
                        f"world took in {want}")
        return None

    def _count_keys(self, prefix: str) -> list[str]:
        counts = self.held.done.counts if self.held.done else None
        return [k for k in counts or {} if k.startswith(prefix)]

    def snapshots(self) -> str | None:
        h = self.held
        # a controller of someone else's may put none (docs/protocol.md): one that puts
        # snapshots puts one at every snapshot tick it answers
        snapshotting = {owner for owner, _tick in h.parts}
        if self.every:
            for tick in range(self.first, self.last + 1):
                if tick % self.every:
                    continue
                owners = ["world", *(r for r in h.ids.get(tick, ())
                                     if h.cmds[(r, tick)] and r in snapshotting)]
                for owner in owners:
                    missing = _whole(owner, tick, h.parts.get((owner, tick), []))
                    if missing is not None:
                        return missing
        parts = sum(len(p) for (owner, _t), p in h.parts.items() if owner == "world")
        return _compare("state/world", parts, self.expected("state/world"))


def _whole(owner: str, tick: int, parts: list[StatePart]) -> str | None:
    """Why the snapshot of ``owner`` at ``tick`` is not whole (None: it is)."""
    if not parts:
        return f"state/{owner} of tick {tick}: missing"
    got = Counter(p.part for p in parts)
    of = parts[0].parts
    for k in range(of):
        if got[k] != 1:
            return (f"state/{owner} of tick {tick}: part {k} of {of} " +
                    ("missing" if not got[k] else f"logged {got[k]} times"))
    return None


def _compare(key: str, logged: int, put: int) -> str | None:
    if logged == put:
        return None
    if logged < put:
        return f"{key}: {put - logged} missing ({logged:,} in the log, world put {put:,})"
    return f"{key}: {logged - put} more in the log than world put ({logged:,} against {put:,})"


def verdict_line(path: Path, v: Verdict) -> str:
    """What ``swarm log verify`` prints."""
    if v.missing is not None:
        return f"{path}: {v.missing}"
    return (f"{path}: complete: ticks {v.first_tick}-{v.last_tick}, {v.robots} robots, "
            f"{v.messages:,} messages of the run: every clock, pose, command, event and "
            "snapshot world put is there, once")


def as_dict(v: Verdict) -> dict[str, Any]:
    """The verdict as plain values (tests, tools)."""
    return {"missing": v.missing, "first_tick": v.first_tick, "last_tick": v.last_tick,
            "robots": v.robots, "messages": v.messages}

