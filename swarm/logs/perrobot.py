"""A log's per-tick records read as per-robot ones: ``pose/<robot>`` and ``cmd/<robot>``.

Logs of layout 1 with at most ``[log] per_robot_max`` robots held a channel per
robot; ``swarm log cat --topic '*/pose/f1'`` read them. A log laid out per tick
(every log of layout 2, and the larger ones of layout 1) holds the same
messages in its per-tick records, and :func:`per_robot_messages` gives them
back as the per-robot channels held them, byte for byte: a robot's pose of tick
k from the clock and ``notes`` of tick k (layout 2) or the entry of ``poses``
(layout 1), as :func:`~swarm.bus.codec.pose_msg_of_body` writes it; a command
from its tick's ``cmds``, at its own time. Each topic's sequence numbers count
its records from the log's start, as a channel's did.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Iterator
from typing import Any

from swarm.bus.codec import decode, pose_msg_of_body
from swarm.logs.layout import pose_entries
from swarm.logs.reader import LogMessage, RunLog

#: How many ticks a clock waits for its ``notes`` (or the other way round) at most.
PENDING_TICKS = 64


def names_per_robot(pattern: str | None) -> bool:
    """Whether a topic glob asks for per-robot channels (it names ``pose/`` or ``cmd/``)."""
    return pattern is not None and ("pose/" in pattern or "cmd/" in pattern)


def per_robot_messages(log: RunLog, pattern: str, start_ns: int | None = None,
                       end_ns: int | None = None) -> Iterator[LogMessage]:
    """The ``pose/<robot>`` and ``cmd/<robot>`` messages whose topic matches ``pattern``
    that the log's per-tick records hold, in log-time order (none from a log that has
    the per-robot channels themselves)."""
    clock = log.topic("clock")
    if clock is None or any(c.topic.startswith("swarm/") and ("/pose/" in c.topic or
                                                              "/cmd/" in c.topic)
                            for c in log.channels()):
        return
    prefix = clock.rsplit("/", 1)[0]
    poses = log.topic("poses")  # layout 1; layout 2 has the clock and notes instead
    topics = [t for t in ([poses] if poses else [clock, log.topic("notes")]) + [
        log.topic("cmds")] if t is not None]
    sequence: dict[str, int] = {}
    joiner = _PoseJoin()
    for m in log.messages(topics, end_ns=end_ns):
        for topic, t_ns, data in _expand(m, prefix, joiner):
            seq = sequence.get(topic, 0)
            sequence[topic] = seq + 1
            if fnmatch.fnmatchcase(topic, pattern) and (start_ns is None or t_ns >= start_ns) \
                    and (end_ns is None or t_ns <= end_ns):
                yield LogMessage(topic, t_ns, seq, data)


def _expand(m: LogMessage, prefix: str, joiner: _PoseJoin
            ) -> Iterator[tuple[str, int, bytes]]:
    """The per-robot messages one per-tick record holds: (topic, log time ns, payload)."""
    leaf = m.topic.rsplit("/", 1)[1]
    if leaf == "cmds":
        for robot, data in m.msg["cmds"]:
            yield f"{prefix}/cmd/{robot}", round(float(decode(data)["t"]) * 1e9), data
        return
    if leaf == "poses":
        msg = m.msg
        bodies = msg["robots"].items()
    else:
        msg, bodies = joiner.add(leaf, m.msg)
    for robot, body in bodies:
        yield f"{prefix}/pose/{robot}", m.log_time_ns, pose_msg_of_body(msg["tick"], msg["t"],
                                                                        body)


class _PoseJoin:
    """Clocks and ``notes`` by tick, until both of a tick are in: then its entries."""

    def __init__(self) -> None:
        self.clocks: dict[int, dict[str, Any]] = {}
        self.notes: dict[int, dict[str, Any]] = {}

    def add(self, leaf: str, msg: dict[str, Any]
            ) -> tuple[dict[str, Any], list[tuple[str, dict[str, Any]]]]:
        """Take a clock or a ``notes`` record: (the ``notes`` record, its tick's entries),
        or ({}, []) while the other half of its tick is not in."""
        tick = int(msg["tick"])
        mine, other = (self.clocks, self.notes) if leaf == "clock" else (self.notes, self.clocks)
        if tick not in other:
            mine[tick] = msg
            for old in [k for k in mine if k < tick - PENDING_TICKS]:
                del mine[old]
            return {}, []
        clock, notes = (msg, other.pop(tick)) if leaf == "clock" else (other.pop(tick), msg)
        return notes, pose_entries(clock, notes)
