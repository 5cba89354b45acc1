"""Comparing two run logs message by message (determinism checks)."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from swarm.logs.reader import iter_messages

#: Channels that carry the lockstep's data (events may interleave differently): one
#: record a tick each (swarm.logs.layout), or, in logs of layout 1, per robot.
LOCKSTEP = ("clock", "notes", "cmds", "pose", "cmd", "poses")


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


def first_difference(a: str | Path, b: str | Path) -> str | None:
    """None when both logs hold the same lockstep messages, byte for byte."""
    sa, sb = lockstep_streams(a), lockstep_streams(b)
    if set(sa) != set(sb):
        return f"channels differ: {sorted(set(sa) ^ set(sb))}"
    for leaf in sorted(sa):
        if len(sa[leaf]) != len(sb[leaf]):
            return f"{leaf}: {len(sa[leaf])} vs {len(sb[leaf])} messages"
        for i, (x, y) in enumerate(zip(sa[leaf], sb[leaf], strict=True)):
            if x != y:
                return f"{leaf}: message {i} differs"
    return None
