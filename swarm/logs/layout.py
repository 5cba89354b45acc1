"""The log's lockstep records, one of each a tick (log layout 3, docs/protocol.md "The log").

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

Layout 3 (this one) writes the ``clock`` and ``cmds`` records as byte planes
(:func:`log_record`): the same bytes, but the k-th byte of every pose (of every
command of a size) side by side, so that zstd meets a float's sign and exponent
bytes together, which differ little from robot to robot, and its low mantissa
bytes apart from them (docs/benchmarks.md, bench_logs: 22 % fewer bytes a tick
at 1,000 robots). The planes are a rearrangement and nothing else: the reader gives
back the bus payload byte for byte (:func:`bus_payload`), and a payload that would
not come back so is written as it came. A log of layout 2 holds only such records.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any

import msgpack
import numpy as np

from swarm.bus.codec import encode
from swarm.bus.messages import MAX_ROBOTS, PosesMsg
from swarm.model.posetable import BYTES_PER_POSE

#: The version of the log's layout, in the ``swarm`` metadata record (``log_layout``);
#: a log without it is of layout 1.
LOG_LAYOUT = 3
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


# -- layout 3: the clock's and the commands' bytes as planes ------------------------
#: The fields of a bus clock, in the order world's clock_msg puts them.
_CLOCK_KEYS = ["_v", "tick", "t", "ids", "xyt"]
#: The fields of a bus ``cmds``, in the order cmds_msg puts them (``last`` may follow).
_CMDS_KEYS = ["_v", "tick", "t", "cmds"]
#: The leaves whose records :func:`log_record` lays out as planes, and the layout since.
PLANED_LEAVES = ("clock", "cmds")
PLANES_SINCE = 3


def _planes(rows: bytes, width: int) -> bytes:
    """``rows`` (rows of ``width`` bytes, one after the other) as planes: every row's
    first byte, then every row's second byte, …"""
    return np.frombuffer(rows, np.uint8).reshape(-1, width).T.tobytes()


def _rows(planes: bytes, width: int) -> bytes:
    """The rows that :func:`_planes` made ``planes`` of."""
    return np.frombuffer(planes, np.uint8).reshape(width, -1).T.tobytes()


def _pack(value: Mapping[str, Any]) -> bytes:
    data: bytes = msgpack.packb(value, use_bin_type=True)
    return data


def _clock_record(m: Mapping[str, Any]) -> bytes | None:
    xyt, ids = m.get("xyt"), m.get("ids")
    if list(m) != _CLOCK_KEYS or type(xyt) is not bytes or type(ids) is not list \
            or not ids or len(xyt) != BYTES_PER_POSE * len(ids):
        return None
    return _pack({"_v": m["_v"], "tick": m["tick"], "t": m["t"], "ids": ids,
                  "xyt_planes": _planes(xyt, BYTES_PER_POSE)})


def _cmds_record(m: Mapping[str, Any]) -> bytes | None:
    keys, cmds = list(m), m.get("cmds")
    if keys not in (_CMDS_KEYS, [*_CMDS_KEYS, "last"]) or type(cmds) is not list or not all(
            type(c) is list and len(c) == 2 and type(c[1]) is bytes and c[1] for c in cmds):
        return None
    payloads = [c[1] for c in cmds]
    sizes = [len(p) for p in payloads]
    planes = b"".join(_planes(b"".join(p for p in payloads if len(p) == size), size)
                      for size in sorted(set(sizes)))
    last = {"last": m["last"]} if "last" in m else {}
    return _pack({"_v": m["_v"], "tick": m["tick"], "t": m["t"], "ids": [c[0] for c in cmds],
                  "sizes": sizes, "cmd_planes": planes, **last})


def _cmd_payloads(sizes: Sequence[int], planes: bytes) -> list[bytes]:
    """The commands' payloads that :func:`_cmds_record` laid out as ``planes``
    (ValueError if ``sizes`` do not add up to them)."""
    if sum(sizes) != len(planes):
        raise ValueError("planes of another length")
    rows: dict[int, list[bytes]] = {}
    at = 0
    for size, n in sorted(Counter(sizes).items()):
        flat = _rows(planes[at:at + size * n], size)
        at += size * n
        rows[size] = [flat[i * size:(i + 1) * size] for i in range(n - 1, -1, -1)]
    return [rows[size].pop() for size in sizes]


#: The one field of a record that holds a payload as it came which would otherwise
#: read as planes (no bus payload has it alone: see :func:`log_record`).
AS_IT_CAME = "as_it_came"


def log_record(leaf: str, data: bytes) -> bytes:
    """What the log holds for the bus payload ``data`` of key ``leaf`` (layout 3).

    A clock with its poses (``xyt``) as ``xyt_planes``, a ``cmds`` with its commands
    as ``ids``, ``sizes`` and ``cmd_planes`` (the payloads of each size, smallest
    first, as planes), when msgpack encodes the payload again byte for byte (a float32,
    a longer int form than needed or a key twice would not come back from planes).
    Any other payload as it came, unless :func:`bus_payload` would read it as another
    (one shaped like a record of planes, which no bus decoder takes): that one inside
    a map of :data:`AS_IT_CAME` alone. So ``bus_payload(leaf, log_record(leaf, data))``
    is ``data`` for any bytes.
    """
    if leaf not in PLANED_LEAVES:
        return data
    record = _planed(leaf, data)
    if record is not None:
        return record
    if bus_payload(leaf, data) == data:
        return data
    return _pack({AS_IT_CAME: data})


def _planed(leaf: str, data: bytes) -> bytes | None:
    """The record of planes of a canonical clock or ``cmds`` (None for any other)."""
    try:
        m = msgpack.unpackb(data, raw=False)
    except (msgpack.ExtraData, msgpack.FormatError, msgpack.StackError, ValueError):
        return None
    if not isinstance(m, dict) or _pack(m) != data:
        return None
    return _clock_record(m) if leaf == "clock" else _cmds_record(m)


_CLOCK_RECORD_KEYS = ["_v", "tick", "t", "ids", "xyt_planes"]
_CMDS_RECORD_KEYS = ["_v", "tick", "t", "ids", "sizes", "cmd_planes"]


def bus_payload(leaf: str, record: bytes) -> bytes:
    """The bus payload that the log's ``record`` of key ``leaf`` holds (the inverse of
    :func:`log_record`): a clock's or a ``cmds``' planes undone (only the form of that
    leaf, with exactly its fields), a record of :data:`AS_IT_CAME` unwrapped; any other
    record (layout 2, one written as it came, one whose planes do not unpack: the
    tools then refuse it as any bad payload) is its payload. Never raises."""
    if leaf not in PLANED_LEAVES:
        return record
    try:
        m = msgpack.unpackb(record, raw=False)
        if not isinstance(m, dict):
            return record
        keys, inner = list(m), m.get(AS_IT_CAME)
        if keys == [AS_IT_CAME] and isinstance(inner, bytes):
            return inner
        if leaf == "clock" and keys == _CLOCK_RECORD_KEYS \
                and type(m["xyt_planes"]) is bytes:
            return _pack({"_v": m["_v"], "tick": m["tick"], "t": m["t"], "ids": m["ids"],
                          "xyt": _rows(m["xyt_planes"], BYTES_PER_POSE)})
        if leaf == "cmds" and keys in (_CMDS_RECORD_KEYS, [*_CMDS_RECORD_KEYS, "last"]):
            planes, ids, sizes = m["cmd_planes"], m["ids"], m["sizes"]
            if type(planes) is bytes and type(ids) is list and type(sizes) is list \
                    and len(ids) == len(sizes) <= MAX_ROBOTS \
                    and all(type(n) is int and n > 0 for n in sizes):
                cmds = [[r, p] for r, p in zip(ids, _cmd_payloads(sizes, planes),
                                               strict=True)]
                last = {"last": m["last"]} if "last" in m else {}
                return _pack({"_v": m["_v"], "tick": m["tick"], "t": m["t"], "cmds": cmds,
                              **last})
    except (msgpack.ExtraData, msgpack.FormatError, msgpack.StackError, ValueError,
            KeyError, TypeError):
        pass
    return record


def planed_leaf(topic: str) -> str | None:
    """The leaf (``clock``, ``cmds``) of a run's topic whose records are laid out as
    planes, None for any other topic (the writer and the reader ask the same)."""
    parts = topic.split("/")
    if len(parts) == 3 and parts[0] == "swarm" and parts[2] in PLANED_LEAVES:
        return parts[2]
    return None


def bus_payload_of(topic: str, data: bytes) -> bytes:
    """The bus payload of a log message of ``topic``: :func:`bus_payload` for a run's
    ``clock`` and ``cmds``, any other as it is."""
    leaf = planed_leaf(topic)
    return data if leaf is None else bus_payload(leaf, data)
