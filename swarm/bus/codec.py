"""The one codec of the bus: msgpack maps with a schema version.

Every payload is a map whose ``_v`` is :data:`SCHEMA_VERSION`. Simulated time
travels in the payload (``t``, seconds; ``tick``), never in zenoh's own
timestamps (those are the router's hybrid logical clock).
"""

from __future__ import annotations

import struct
import threading
from collections.abc import Mapping, Sequence
from typing import Any

import msgpack

from swarm.model.kinematics import Pose
from swarm.model.posetable import PoseTable, unpack_xyt

SCHEMA_VERSION = 1


class CodecError(ValueError):
    """A payload that is not msgpack, not a map, or not of :data:`SCHEMA_VERSION`."""

    pass


#: One packer per thread, kept: ``msgpack.packb`` makes a new one (and its buffer) for
#: every message, and in a process of a 128-follower swarm, whose caches the other
#: processes have emptied since its last tick, that cost 2.5x what a kept one does.
_packers = threading.local()


def encode(payload: dict[str, Any]) -> bytes:
    """``payload`` as a msgpack map, stamped with ``_v`` = :data:`SCHEMA_VERSION`
    (the bytes ``msgpack.packb(..., use_bin_type=True)`` gives)."""
    packer = getattr(_packers, "packer", None)
    if packer is None:
        packer = _packers.packer = msgpack.Packer(use_bin_type=True)
    data: bytes = packer.pack({"_v": SCHEMA_VERSION, **payload})
    return data


def decode(data: bytes) -> dict[str, Any]:
    """The map in ``data`` (``_v`` included); :class:`CodecError` if it is not one of ours.

    A clock's packed poses (``ids``, ``xyt``) come back as the ``poses`` map
    id → [x, y, θ] that clocks held before they were packed: the one readable form
    of a clock for the log tools, the Foxglove mirror and ``swarm log cat``, which
    read old logs and new ones alike. (The nodes decode the bus with
    :mod:`swarm.bus.messages`, which checks everything and keeps the pack.)
    """
    try:
        msg = msgpack.unpackb(data, raw=False, strict_map_key=False)
    except (msgpack.ExtraData, msgpack.FormatError, msgpack.StackError, ValueError) as exc:
        raise CodecError(f"not a msgpack payload: {exc}") from None
    if not isinstance(msg, dict) or msg.get("_v") != SCHEMA_VERSION:
        version = msg.get("_v") if isinstance(msg, dict) else "?"
        raise CodecError(f"unsupported payload (schema {version})")
    if type(msg.get("xyt")) is bytes and "ids" in msg:  # a clock: no other field is bin
        try:
            ids, xyt = msg.pop("ids"), msg.pop("xyt")
            flat = iter(unpack_xyt(len(ids), xyt))
            msg["poses"] = dict(zip(ids, map(list, zip(flat, flat, flat, strict=True)),
                                    strict=True))
        except (KeyError, TypeError, ValueError, struct.error) as exc:
            raise CodecError(f"a clock whose poses do not unpack: {exc}") from None
    return msg


def pose_msg(tick: int, t: float, pose: tuple[float, float, float],
             note: dict[str, Any] | None = None) -> bytes:
    """A robot's pose; ``note`` tells which command moved it there and what the
    network did to it (``cmd_tick``, ``cmd_rx``, ``stale``)."""
    return encode({"tick": tick, "t": t, "x": pose[0], "y": pose[1], "theta": pose[2],
                   **(note or {})})


def poses_msg(tick: int, t: float, poses: Mapping[str, tuple[float, float, float]],
              notes: Mapping[str, dict[str, Any]],
              cmds: Sequence[tuple[str, bytes]] = ()) -> bytes:
    """Every robot's pose of tick k with its note, in one message (``poses``): each
    entry of ``robots`` is what :func:`pose_msg` puts in ``pose/<robot>``, but
    ``tick`` and ``t``. One message a tick instead of one per robot; the recorder
    writes each robot's ``pose/<robot>`` from it (:func:`pose_msg_of_body`).

    ``cmds``: the commands world took in since its last relay, as a ``cmds`` message
    carries them (:func:`cmds_msg`), when they ride in the tick's ``poses`` instead of
    a message of their own (none: no ``cmds`` field)."""
    body: dict[str, Any] = {"tick": tick, "t": t, "robots": {
        r: {"x": p[0], "y": p[1], "theta": p[2], **(notes.get(r) or {})}
        for r, p in poses.items()}}
    if cmds:
        body["cmds"] = [[r, data] for r, data in cmds]
    return encode(body)


def pose_msg_of_body(tick: int, t: float, body: Mapping[str, Any]) -> bytes:
    """``pose/<robot>`` from its entry in a ``poses`` message: the bytes :func:`pose_msg`
    gives for the same pose and note."""
    return encode({"tick": tick, "t": t, **body})


def cmd_msg(tick: int, t: float, v: float, omega: float,
            info: dict[str, Any] | None = None) -> bytes:
    """A command; ``info`` tells which poses it was computed from (``obs_tick``)
    and what the network did to them (``rx``)."""
    return encode({"tick": tick, "t": t, "v_lin": v, "omega": omega, **(info or {})})


def cmds_msg(tick: int, t: float, cmds: Sequence[tuple[str, bytes]], last: bool = False
             ) -> bytes:
    """The commands world took in since its last relay (``(robot, cmd/<robot>
    payload)``, in the order they came), put on at tick ``tick`` (sim time ``t`` s):
    the recorder logs each as the ``cmd/<robot>`` message it was, so the controllers'
    commands cross the bus once, to world, and not also to the recorder. ``last``:
    world's last of the run, put after its drain (the recorder's end)."""
    return encode({"tick": tick, "t": t, "cmds": [[r, data] for r, data in cmds],
                   **({"last": True} if last else {})})


def clock_msg(tick: int, t: float, poses: Mapping[str, Pose]) -> bytes:
    """Tick k, t_k and every robot's pose of tick k: one message per controller per tick.

    The poses travel packed: ``ids`` (the robots, in order) and ``xyt``, their
    (x, y, θ) as little-endian float64 bytes, 24 per robot (read as a
    :class:`~swarm.model.posetable.PoseTable`); every controller decodes the clock
    each tick, and a map of N three-element arrays cost it 4N Python objects.
    """
    return encode({"tick": tick, "t": t, "ids": list(poses), "xyt": PoseTable.pack(poses)})


#: A tick no run reaches (2**53, messages.MAX_TICK): its msgpack is the longest.
_LONGEST_TICK = 2**53


#: A pose's note with every field there, each at its longest (``poses``).
_LONGEST_NOTE = {"cmd_tick": _LONGEST_TICK, "cmd_rx": {"dropped": True, "delay": 0.0},
                 "stale": True, "parked": True}


def poses_bytes_max(ids: Sequence[str]) -> int:
    """How long ``poses`` of the robots ``ids`` can be without a relay, whatever its
    tick, time, values and notes (every note full, each at its longest)."""
    return len(poses_msg(_LONGEST_TICK, 0.0, dict.fromkeys(ids, (0.0, 0.0, 0.0)),
                         dict.fromkeys(ids, _LONGEST_NOTE)))


def largest_tick_bytes(ids: Sequence[str]) -> int:
    """How long the largest message world puts in a tick can be, for the robots ``ids``:
    the clock, ``poses`` (every note full) or ``cmds`` (a command of each robot, every
    field a controller of this version sends there), whatever their ticks, times and
    values (a float is 9 bytes in msgpack, an int up to 2**53 at most 9)."""
    poses = dict.fromkeys(ids, (0.0, 0.0, 0.0))
    cmd = cmd_msg(_LONGEST_TICK, 0.0, 0.0, 0.0,
                  {"obs_tick": _LONGEST_TICK, "rx": {"dropped": True, "delay": 0.0}})
    return max(len(clock_msg(_LONGEST_TICK, 0.0, poses)), poses_bytes_max(ids),
               len(cmds_msg(_LONGEST_TICK, 0.0, [(r, cmd) for r in ids], last=True)))


#: The most bytes of a snapshot one ``state/<owner>`` message carries: a snapshot is
#: cut into parts of this size, so that every message world or a controller puts in
#: a tick stays far within what a low-latency link carries (32 KiB, docs/protocol.md).
#: Pinned to ``messages.MAX_STATE_PART_BYTES`` by a test.
STATE_PART_BYTES = 16 * 1024


def state_msgs(tick: int, t: float, state: dict[str, Any]) -> list[bytes]:
    """``state/<owner>``: the snapshot ``state`` (a plain map, :mod:`swarm.model.snapshot`)
    of tick ``tick`` (sim time ``t`` s) as msgpack, cut into the parts that carry it
    (``part`` of ``parts``, each with a piece of the bytes, in order)."""
    whole = encode(state)
    pieces = [whole[i:i + STATE_PART_BYTES] for i in range(0, len(whole), STATE_PART_BYTES)]
    return [encode({"tick": tick, "t": t, "part": k, "parts": len(pieces), "data": piece})
            for k, piece in enumerate(pieces)]


def restore_msg(owner: str, parts: Sequence[bytes], clocks: Sequence[bytes]) -> bytes:
    """What one process of a fork starts from (a file the launcher writes): ``owner``'s
    snapshot as its logged ``state/<owner>`` parts, and the clocks it names."""
    return encode({"owner": owner, "parts": list(parts), "clocks": list(clocks)})


def end_msg(t: float, tick: int) -> bytes:
    """``lockstep/end``: the run is over and ``tick`` was its last (sim time ``t`` s).
    The controllers stop on it once they have answered that tick's clock; they do not
    listen for ``event/done``, whose size grows with the run (its collisions
    unbounded), since a low-latency link carries no message beyond
    ``swarm.bus.session.LOW_LATENCY_MESSAGE_MAX``."""
    return encode({"t": t, "tick": tick})


def event_msg(t: float, tick: int, body: dict[str, Any]) -> bytes:
    """An event of tick ``tick`` (sim time ``t`` s): ``event/<kind>``."""
    return encode({"t": t, "tick": tick, **body})


def path_msg(robot: str, points: list[tuple[float, float]]) -> bytes:
    """A planned path: waypoints (x m, y m) from start to goal, ``path/<robot>``."""
    return encode({"t": 0.0, "robot": robot, "points": [list(p) for p in points]})
