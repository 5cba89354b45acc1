"""The snapshots of a run log: which ticks have one, and one read back whole.

World and every controller put a snapshot of their state at the snapshot ticks
(``[log] snapshot_every_s``, :mod:`swarm.model.snapshot`), each cut into parts on
``state/<owner>`` (``docs/protocol.md``). :func:`read_snapshot` finds the last
complete one at or before a time and puts it together: world's state, each
controller's, the clocks its links still held (a controller's snapshot names them
by their tick: the log holds every clock) and the leader's path. Every part is
checked by the bus's decoders; what a snapshot says is checked by the model when it
is restored. Anything missing or broken is a :class:`SnapshotRefused`, one line.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarm.bus.messages import (
    Rejected,
    StatePart,
    decode_clock,
    decode_path,
    decode_state_part,
    join_state,
)
from swarm.logs.reader import LogMessage, RunLog
from swarm.model.kinematics import Pose

#: Slack when a time given in seconds is matched to a tick (s): a tick's time is
#: tick × dt in float64, so ``--at 26`` is tick 520 at dt = 0.05 s.
TIME_SLACK_S = 1e-9


class SnapshotRefused(ValueError):
    """A log that cannot be forked from (one line: what is missing or broken)."""


@dataclass(frozen=True)
class RunSnapshot:
    """A run's state at the start of tick ``tick`` (sim time ``t`` s), from its log.

    ``world``: world's snapshot; ``controllers``: each controller's, by robot;
    ``clocks``: the poses of the clocks (by tick) the controllers' links held, as
    :class:`~swarm.model.posetable.PoseTable`; ``clock_payloads``: the same clocks as
    logged; ``parts``: every logged part of the snapshot by owner (payloads);
    ``path``: the leader's A* path of the log and ``path_payload`` its message (None
    if the log has none); ``run``: the log's run id; ``last_tick``: the log's last
    clock."""

    run: str
    tick: int
    t: float
    world: Mapping[str, Any]
    controllers: dict[str, Mapping[str, Any]]
    clocks: dict[int, Mapping[str, Pose]]
    clock_payloads: dict[int, bytes]
    parts: dict[str, list[bytes]]
    path: list[tuple[float, float]] | None
    path_payload: bytes | None
    last_tick: int
    owners: list[str] = field(default_factory=list)


def _prefix(log: RunLog) -> str:
    run = log.metadata().get("swarm", {}).get("run")
    if not run:
        clock = log.topic("clock")
        if clock is None:
            raise SnapshotRefused("no clock: not a run log of swarm")
        return clock.rsplit("/", 1)[0]
    return f"swarm/{run}"


def snapshot_ticks(log: RunLog) -> list[int]:
    """The ticks at which the log holds world's snapshot (each part of it)."""
    prefix = _prefix(log)
    seen: dict[int, set[int]] = {}
    parts: dict[int, int] = {}
    for m in log.messages([f"{prefix}/state/world"]):
        try:
            p = decode_state_part(m.data, "world")
        except Rejected:
            continue
        seen.setdefault(p.tick, set()).add(p.part)
        parts[p.tick] = p.parts
    return sorted(k for k, got in seen.items() if len(got) == parts[k])


def read_snapshot(path: Path, at_s: float, history: bool = False) -> RunSnapshot:
    """The last snapshot of the log at ``path`` at or before ``at_s`` (sim s);
    ``history``: with every clock before it too (a run with metrics of its own)."""
    with RunLog(path) as log:
        prefix = _prefix(log)
        last = log.last("clock")
        if last is None:
            raise SnapshotRefused("no clock: not a run log of swarm")
        last_clock = decode_clock(last.data)
        if at_s > last_clock.t + TIME_SLACK_S:
            raise SnapshotRefused(f"--at {at_s:g} s is past the log's end (its last tick "
                                  f"is {last_clock.tick}, t = {last_clock.t:g} s)")
        ticks = snapshot_ticks(log)
        if not ticks:
            raise SnapshotRefused("the log holds no snapshot (its run had [log] "
                                  "snapshot_every_s = 0, or came before snapshots)")
        dt = last_clock.t / last_clock.tick if last_clock.tick else 0.0
        chosen = [k for k in ticks if k * dt <= at_s + TIME_SLACK_S]
        if not chosen:
            raise SnapshotRefused(f"no snapshot at or before t = {at_s:g} s (the first "
                                  f"is at tick {ticks[0]})")
        return _read_at(log, prefix, chosen[-1], last_clock.tick, history)


def _state_messages(log: RunLog, prefix: str, tick: int) -> Iterator[tuple[str, LogMessage]]:
    """The state parts logged at ``tick``'s time, with their owner."""
    topics = [c.topic for c in log.channels() if c.topic.startswith(f"{prefix}/state/")]
    t_ns = _tick_time_ns(log, prefix, tick)
    for m in log.messages(topics, start_ns=t_ns, end_ns=t_ns):
        yield m.topic.rsplit("/", 1)[1], m


def _tick_time_ns(log: RunLog, prefix: str, tick: int) -> int:
    """The log time (ns) of world's messages of ``tick`` (its clock's, if logged)."""
    for m in log.messages([f"{prefix}/state/world"]):
        p = decode_state_part(m.data, "world")
        if p.tick == tick:
            return m.log_time_ns
    raise SnapshotRefused(f"no snapshot of world at tick {tick}")


def _read_at(log: RunLog, prefix: str, tick: int, last_tick: int, history: bool
             ) -> RunSnapshot:
    parts: dict[str, list[tuple[StatePart, bytes]]] = {}
    for owner, m in _state_messages(log, prefix, tick):
        try:
            p = decode_state_part(m.data, owner)
        except Rejected as exc:
            raise SnapshotRefused(f"a broken snapshot part at tick {tick}: {exc}") from None
        if p.tick == tick:
            parts.setdefault(owner, []).append((p, m.data))
    states: dict[str, Mapping[str, Any]] = {}
    payloads: dict[str, list[bytes]] = {}
    for owner, got in parts.items():
        got.sort(key=lambda item: item[0].part)
        payloads[owner] = [data for _p, data in got]
        try:
            states[owner] = join_state([p for p, _data in got]).state
        except Rejected as exc:
            raise SnapshotRefused(f"the snapshot of {owner} at tick {tick}: {exc}") from None
    world = states.pop("world", None)
    if world is None:
        raise SnapshotRefused(f"no snapshot of world at tick {tick}")
    clocks, clock_payloads = _clocks(log, prefix, tick, states, history)
    path, path_payload = _path(log, prefix)
    return RunSnapshot(prefix.split("/", 1)[1], tick, parts["world"][0][0].t, world, states, clocks,
                       clock_payloads, payloads, path, path_payload, last_tick,
                       ["world", *states])


def referenced_ticks(state: Mapping[str, Any]) -> set[int]:
    """The ticks of the clocks a controller's snapshot names (its link's newest and
    those under way); what is not as it should be is left to the model's restore."""
    out: set[int] = set()
    inbox = state.get("inbox")
    if not isinstance(inbox, Mapping):
        return out
    rows = [inbox.get("latest")]
    link = inbox.get("link")
    if isinstance(link, Mapping) and isinstance(link.get("queue"), (list, tuple)):
        rows += list(link["queue"])
    for row in rows:
        if isinstance(row, (list, tuple)) and row and type(row[0]) is int and row[0] >= 0:
            out.add(row[0])
    return out


def _clocks(log: RunLog, prefix: str, tick: int, states: Mapping[str, Mapping[str, Any]],
            history: bool) -> tuple[dict[int, Mapping[str, Pose]], dict[int, bytes]]:
    """The clocks the controllers' snapshots name (every one before ``tick`` if
    ``history``), read from the log."""
    wanted: set[int] = set(range(tick)) if history else set()
    for state in states.values():
        wanted |= referenced_ticks(state)
    poses: dict[int, Mapping[str, Pose]] = {}
    payloads: dict[int, bytes] = {}
    if not wanted:
        return poses, payloads
    topic = f"{prefix}/clock"
    end_ns = _tick_time_ns(log, prefix, tick)
    low = min(wanted)
    for m in log.messages([topic], end_ns=end_ns, reverse=True):
        try:
            clock = decode_clock(m.data)
        except Rejected as exc:
            raise SnapshotRefused(f"a broken clock before tick {tick}: {exc}") from None
        if clock.tick in wanted:
            poses[clock.tick] = clock.poses
            payloads[clock.tick] = m.data
        if clock.tick <= low:
            break
    missing = sorted(wanted - set(poses))
    if missing:
        raise SnapshotRefused(f"the snapshot at tick {tick} names the clock of tick "
                              f"{missing[0]}, which the log does not hold")
    return poses, payloads


def _path(log: RunLog, prefix: str) -> tuple[list[tuple[float, float]] | None, bytes | None]:
    """The leader's path of the log and its message, if it has one."""
    for m in log.messages([f"{prefix}/path/leader"]):
        try:
            return [(x, y) for x, y in decode_path(m.data, "leader").points], m.data
        except Rejected as exc:
            raise SnapshotRefused(f"a broken path/leader: {exc}") from None
    return None, None
