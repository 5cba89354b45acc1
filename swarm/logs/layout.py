"""The log's lockstep records, one of each a tick (log layout 2, docs/protocol.md "The log").

Every run is logged per tick, whatever its size:

- ``clock``: world's clock as it crossed the bus (every robot's pose of tick k,
  packed);
- ``notes``: :func:`notes_msg`, what world noted of each robot's pose of tick k
  (``cmd_tick``, ``cmd_rx``, ``stale``, ``parked``): world's ``poses`` message
  without the positions, which are the clock's (world puts the same in both);
- ``cmds``: every command computed for tick k, each the bytes its controller sent
  (:mod:`swarm.logs.batches`).

So three records a tick instead of 2N + 1, and each pose once: logged as it
came, ``poses`` repeated the clock's positions (big-endian in msgpack, where the
clock's are little-endian, so compression found nothing to share), the largest
part of a compressed tick at 1,000 robots (docs/benchmarks.md, bench_logs).
Logs of layout 1 (per robot up to ``[log] per_robot_max``, else ``poses`` and
``cmds``) are read as before (:mod:`swarm.logs.perrobot` shows either as
per-robot records).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from swarm.bus.codec import encode
from swarm.bus.messages import ClockMsg, PosesMsg

#: The version of the log's layout, in the ``swarm`` metadata record (``log_layout``);
#: a log without it is of layout 1.
LOG_LAYOUT = 2
#: The fields of a ``poses`` entry that the clock carries (the rest are its notes).
POSITION_FIELDS = ("x", "y", "theta")


def log_layout(metadata: Mapping[str, Mapping[str, str]]) -> int:
    """The layout of a log from its metadata records (1: a log without ``log_layout``)."""
    try:
        return int(metadata.get("swarm", {}).get("log_layout", "1"))
    except ValueError:
        return 1


def notes_msg(tick: int, t: float, notes: Mapping[str, Mapping[str, Any]]) -> bytes:
    """The ``notes`` record of tick ``tick`` (sim time ``t`` s): each robot's note
    (only robots that have one, in the clock's order)."""
    return encode({"tick": tick, "t": t, "notes": dict(notes)})


def notes_of_poses(poses: PosesMsg) -> bytes:
    """The ``notes`` record of a checked ``poses`` message: each entry as it came, but
    its ``x``, ``y``, ``theta`` (the bytes :func:`notes_msg` gives for the same notes)."""
    notes = {}
    for robot, body in poses.bodies.items():
        note = {k: v for k, v in body.items() if k not in POSITION_FIELDS}
        if note:
            notes[robot] = note
    return notes_msg(poses.tick, poses.t, notes)


def pose_entries(clock: Mapping[str, Any], notes: Mapping[str, Any]
                 ) -> list[tuple[str, dict[str, Any]]]:
    """Every robot's entry of world's ``poses`` of a tick, from the decoded clock and
    ``notes`` record of that tick: its position (the clock's) and its note, in the
    clock's order."""
    own = notes["notes"]
    return [(r, {"x": p[0], "y": p[1], "theta": p[2], **own.get(r, {})})
            for r, p in clock["poses"].items()]


def agrees(clock: ClockMsg, poses: PosesMsg) -> bool:
    """Whether ``poses`` holds the robots of ``clock`` (same tick), in its order, at
    the same positions: then the log's clock and ``notes`` give back every entry."""
    table = clock.poses
    if list(poses.robots) != list(table.ids):
        return False
    flat = table.flat
    return all((p.x, p.y, p.theta) == (flat[3 * i], flat[3 * i + 1], flat[3 * i + 2])
               for i, p in enumerate(poses.robots.values()))
