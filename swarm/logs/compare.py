"""Comparing two run logs message by message (determinism checks, ``swarm log diff``).

:func:`lockstep_streams` gives a log's lockstep messages as they are, channel by
channel. :func:`divergence` says where two logs part: every message keyed by its
tick and its robot (a log's per-tick records, the clock and ``notes`` of layout 2
or ``poses`` of layout 1, and ``cmds``, split into what the ``pose/<robot>`` and
``cmd/<robot>`` channels of a log of layout 1 per robot held, so any layout
compares with any: :mod:`swarm.logs.layout`), the keys taken in
the lockstep's order (tick k's clock, then its poses, then the commands computed
for it), and the first key whose messages differ is decoded to name the robot and
the fields. :func:`first_difference` is the strict check of the determinism tests:
the same messages, byte for byte, channel by channel.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swarm.bus.codec import CodecError, decode, pose_msg_of_body
from swarm.logs.layout import pose_entries
from swarm.logs.reader import iter_messages

#: Channels that carry the lockstep's data (events may interleave differently): one
#: record a tick each (swarm.logs.layout), or, in logs of layout 1, per robot or per
#: tick (``[log] per_robot_max``).
LOCKSTEP = ("clock", "notes", "cmds", "pose", "cmd", "poses")
#: A tick's messages in the lockstep's order: its clock, its poses, the commands of it.
RANK = {"clock": 0, "pose": 1, "cmd": 2}
#: (tick, rank, channel leaf): where a message sits in the lockstep.
Key = tuple[int, int, str]
#: A field that one of two messages does not have.
MISSING = "—"


def lockstep_streams(path: str | Path) -> dict[str, list[bytes]]:
    """Per channel leaf (``pose/f1``, ``clock``…), the payloads in order."""
    streams: dict[str, list[bytes]] = defaultdict(list)
    for m in iter_messages(path):
        if not m.topic.startswith("swarm/"):
            continue  # derived channels (Foxglove), not bus messages
        leaf = "/".join(m.topic.split("/")[2:])
        if leaf.split("/")[0] in LOCKSTEP:
            streams[leaf].append(m.data)
    return dict(streams)


@dataclass(frozen=True)
class Divergence:
    """Where two logs part: the first tick (sim time ``t`` s) and channel (``clock``,
    ``pose/<robot>``, ``cmd/<robot>``) whose messages differ, the robot that names (for
    a clock: the first whose pose differs), and the fields that differ as (field, in
    the first log, in the second); ``only_in``: "a" or "b" when that log alone has a
    message there."""

    tick: int
    t: float | None
    channel: str
    robot: str | None
    fields: tuple[tuple[str, Any, Any], ...] = ()
    only_in: str = ""

    @property
    def where(self) -> str:
        """The tick, its time and the channel."""
        when = f"tick {self.tick}" + ("" if self.t is None else f" (t = {self.t:.2f} s)")
        return f"{when}: {self.channel}"

    def describe(self, names: tuple[str, str] = ("A", "B"), most: int = 4) -> str:
        """One line: :attr:`where`, then at most ``most`` fields of each log."""
        if self.only_in:
            what = f"only in {names[0] if self.only_in == 'a' else names[1]}"
        elif not self.fields:
            what = "the same fields, encoded otherwise"
        else:
            shown = [f"{name} {_shown(x)} vs {_shown(y)}" for name, x, y in self.fields[:most]]
            more = len(self.fields) - most
            what = ", ".join(shown) + (f" and {more} more" if more > 0 else "")
        return f"{self.where}: {what}"


def _shown(value: Any) -> str:
    text = repr(value) if value is not MISSING else MISSING
    return text if len(text) <= 60 else text[:57] + "..."


def keyed(streams: Mapping[str, list[bytes]]) -> dict[Key, list[bytes]]:
    """Every lockstep message by (tick, rank, per-robot leaf), batches split (see the
    module docstring); ValueError for a message that is no lockstep message."""
    out: dict[Key, list[bytes]] = defaultdict(list)
    try:
        clocks = {int(m["tick"]): m for m in map(decode, streams.get("clock", ()))} \
            if "notes" in streams else {}
        for leaf, payloads in streams.items():
            kind = leaf.split("/")[0]
            for data in payloads:
                msg = decode(data)
                tick = int(msg["tick"])
                if kind in ("poses", "notes"):
                    bodies = msg["robots"].items() if kind == "poses" else \
                        pose_entries(clocks[tick], msg) if tick in clocks else []
                    for robot, body in bodies:
                        out[(tick, 1, f"pose/{robot}")].append(
                            pose_msg_of_body(tick, msg["t"], body))
                elif kind == "cmds":
                    for robot, entry in msg["cmds"]:
                        out[(int(decode(entry)["tick"]), 2, f"cmd/{robot}")].append(entry)
                else:
                    out[(tick, RANK[kind], leaf)].append(data)
    except (CodecError, KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ValueError(f"a lockstep message that is not one ({type(exc).__name__}: "
                         f"{exc})") from None
    return dict(out)


def divergence_of(sa: Mapping[str, list[bytes]], sb: Mapping[str, list[bytes]],
                  from_tick: int | None = None) -> Divergence | None:
    """Where the lockstep streams ``sa`` and ``sb`` (:func:`lockstep_streams`) part, from
    tick ``from_tick`` on (None: every tick); None where they do not."""
    ka, kb = keyed(sa), keyed(sb)
    for key in sorted(set(ka) | set(kb)):
        if from_tick is not None and key[0] < from_tick:
            continue
        xa, xb = ka.get(key, []), kb.get(key, [])
        if xa != xb:
            return _explain(key, xa, xb)
    return None


def divergence(a: str | Path, b: str | Path, from_tick: int | None = None
               ) -> Divergence | None:
    """Where the logs at ``a`` and ``b`` part (see :func:`divergence_of`)."""
    return divergence_of(lockstep_streams(a), lockstep_streams(b), from_tick)


def _explain(key: Key, xa: list[bytes], xb: list[bytes]) -> Divergence:
    tick, _rank, leaf = key
    robot = leaf.split("/", 1)[1] if "/" in leaf else None
    if not xa or not xb:
        msg = decode((xa or xb)[0])
        return Divergence(tick, msg.get("t"), leaf, robot, only_in="b" if not xa else "a")
    pair = next(((x, y) for x, y in zip(xa, xb, strict=False) if x != y), None)
    if pair is None:  # one log holds the message again
        more = "a" if len(xa) > len(xb) else "b"
        return Divergence(tick, decode(xa[0]).get("t"), leaf, robot, only_in=more)
    ma, mb = (_readable(decode(x)) for x in pair)
    fields = tuple(field_differences(ma, mb))
    posed = [name for name, _x, _y in fields if name.startswith("poses.")]
    if leaf == "clock" and posed:
        robot = posed[0].split(".")[1]  # poses.<robot>.x
    return Divergence(tick, ma.get("t"), leaf, robot, fields)


def _readable(msg: dict[str, Any]) -> dict[str, Any]:
    """A decoded message without its schema stamp, a clock's poses by name."""
    out = {k: v for k, v in msg.items() if k != "_v"}
    if isinstance(out.get("poses"), dict):
        out["poses"] = {r: dict(zip(("x", "y", "theta"), p, strict=False))
                        for r, p in out["poses"].items()}
    return out


def field_differences(a: Any, b: Any, name: str = "") -> list[tuple[str, Any, Any]]:
    """Every leaf field (dotted ``name``) in which two decoded payloads differ, floats
    to the bit, in ``a``'s order, then the fields only ``b`` has."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[tuple[str, Any, Any]] = []
        for k in [*a, *(k for k in b if k not in a)]:
            out += field_differences(a.get(k, MISSING), b.get(k, MISSING),
                                     f"{name}.{k}" if name else str(k))
        return out
    if isinstance(a, list | tuple) and isinstance(b, list | tuple) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in field_differences(x, y, f"{name}[{i}]")]
    return [] if _same(a, b) else [(name, a, b)]


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isfinite(a) and math.isfinite(b):
        return a.hex() == b.hex()  # -0.0 is not 0.0: the bytes differ
    return type(a) is type(b) and a == b


def first_difference(a: str | Path, b: str | Path) -> str | None:
    """None when both logs hold the same lockstep messages, byte for byte, channel by
    channel; else where they part (:func:`divergence_of`), or how the channels differ
    when they hold the same messages otherwise (another layout, order or grouping)."""
    sa, sb = lockstep_streams(a), lockstep_streams(b)
    if sa == sb:
        return None
    found = divergence_of(sa, sb)
    return found.describe() if found is not None else _channel_difference(sa, sb)


def _channel_difference(sa: Mapping[str, list[bytes]], sb: Mapping[str, list[bytes]]) -> str:
    if set(sa) != set(sb):
        return f"channels differ: {sorted(set(sa) ^ set(sb))}"
    for leaf in sorted(sa):
        if len(sa[leaf]) != len(sb[leaf]):
            return f"{leaf}: {len(sa[leaf])} vs {len(sb[leaf])} messages"
        for i, (x, y) in enumerate(zip(sa[leaf], sb[leaf], strict=True)):
            if x != y:
                return f"{leaf}: message {i} differs (the same messages in another order)"
    return "the same messages"  # not reached: the streams differ
