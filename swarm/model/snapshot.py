"""Snapshots of a run's state: plain values in, plain values out, every field checked.

A snapshot is what a run needs to go on from tick k as if it had never stopped
(``docs/replay.md``): world's truth (:class:`~swarm.model.lockstep.Lockstep`), and
each controller's own (:class:`~swarm.model.runtime.ObservingController`). Every
stateful class of the model has ``snapshot() -> dict`` and ``restore(dict)``: the
dict holds only what msgpack carries exactly (str, int, float64, bool, None, lists
and maps with string keys), so a snapshot survives the bus and the log bit for bit.

The noise and the network faults keep no random state to save: every draw is a
hash of (seed, link or robot, tick) (:mod:`swarm.model.faults`, :mod:`.noise`). What
they do keep is saved: the messages under way on each simulated link, the newest
one a receiver took in, a burst's state. So are the caches that change no result
left out: the contact check's lists (:mod:`.contact_list`) and the guide's A* cache
(:mod:`.guidance`) are made again as they are needed, and what they find is what
measuring everything finds.

Reading a snapshot back trusts nothing: :class:`Fields` checks each field's type and
range and names the first one that is wrong (:class:`SnapshotError`). A snapshot of
a newer layout (:data:`SNAPSHOT_VERSION`) is refused by its number, never misread.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from swarm.model.kinematics import Pose

#: The layout of the snapshots this code writes. A field added, removed or given
#: another meaning bumps it; an older release refuses a newer snapshot by it. Layout 2
#: added world's ``joiners`` (:mod:`swarm.model.joiners`).
SNAPSHOT_VERSION = 2
#: The layouts this code reads: its own, and layout 1 (without ``joiners``: a run of a
#: release before them, which held its joiners' rules nowhere; read as none).
SNAPSHOT_VERSIONS_READ = frozenset({1, 2})
#: Deepest nesting a law's own state may have (its ``state()`` map is level 1).
MAX_LAW_STATE_DEPTH = 8


class SnapshotError(ValueError):
    """A snapshot that cannot be restored: the field (dotted path) and why, one line."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}" if field else reason)
        self.field = field
        self.reason = reason


def check_version(data: Any, what: str) -> int:
    """``data`` is a snapshot map of a layout this code reads
    (:data:`SNAPSHOT_VERSIONS_READ`; a newer one is refused): that layout."""
    if not isinstance(data, Mapping):
        raise SnapshotError(what, "not a map")
    version = data.get("version")
    if type(version) is not int:
        raise SnapshotError(f"{what}.version", "missing or not an integer")
    if version > SNAPSHOT_VERSION:
        raise SnapshotError(f"{what}.version", f"snapshot layout {version} is newer than "
                            f"this release reads ({SNAPSHOT_VERSION}): use the swarm that "
                            "wrote it")
    if version not in SNAPSHOT_VERSIONS_READ:
        raise SnapshotError(f"{what}.version", f"snapshot layout {version}, this release "
                            f"reads {', '.join(map(str, sorted(SNAPSHOT_VERSIONS_READ)))}")
    return version


def _kind(value: object) -> str:
    return {type(None): "nil", bool: "bool", int: "integer", float: "float", str: "string",
            list: "array", tuple: "array", dict: "map"}.get(type(value), type(value).__name__)


class Fields:
    """Checked access to one map of a snapshot, ``at`` its dotted place in it."""

    def __init__(self, data: Any, at: str) -> None:
        if not isinstance(data, Mapping):
            raise SnapshotError(at, f"expected a map, got {_kind(data)}")
        self.data = data
        self.at = at

    def _name(self, name: str) -> str:
        return f"{self.at}.{name}" if self.at else name

    def get(self, name: str) -> Any:
        """Field ``name`` as it is (a :class:`SnapshotError` if it is missing)."""
        if name not in self.data:
            raise SnapshotError(self._name(name), "missing")
        return self.data[name]

    def sub(self, name: str) -> Fields:
        """Field ``name``, a map, to read in turn."""
        return Fields(self.get(name), self._name(name))

    def integer(self, name: str, lo: int = 0, hi: int = 2**53) -> int:
        """Field ``name``, an integer in ``lo .. hi``."""
        return integer(self.get(name), self._name(name), lo, hi)

    def opt_integer(self, name: str, lo: int = 0, hi: int = 2**53) -> int | None:
        """Field ``name``, an integer in ``lo .. hi`` or nil."""
        value = self.get(name)
        return None if value is None else integer(value, self._name(name), lo, hi)

    def number(self, name: str, infinite: bool = False) -> float:
        """Field ``name``, a number (finite unless ``infinite``)."""
        return number(self.get(name), self._name(name), infinite)

    def opt_number(self, name: str) -> float | None:
        """Field ``name``, a finite number or nil."""
        value = self.get(name)
        return None if value is None else number(value, self._name(name))

    def flag(self, name: str) -> bool:
        """Field ``name``, true or false."""
        return boolean(self.get(name), self._name(name))

    def opt_flag(self, name: str) -> bool | None:
        """Field ``name``, true, false or nil."""
        value = self.get(name)
        return None if value is None else boolean(value, self._name(name))

    def text(self, name: str) -> str:
        """Field ``name``, a string."""
        return string(self.get(name), self._name(name))

    def seq(self, name: str) -> Sequence[Any]:
        """Field ``name``, an array."""
        return array(self.get(name), self._name(name))

    def rows(self, name: str, width: int
             ) -> list[tuple[str, Sequence[Any]]]:
        """An array of rows ``[id, ...]`` of ``width`` items each: (id, row, its place)."""
        out = []
        for i, row in enumerate(self.seq(name)):
            at = f"{self._name(name)}[{i}]"
            items = array(row, at, width)
            out.append((string(items[0], f"{at}[0]"), items))
        return out

    def only(self, names: frozenset[str], what: str) -> None:
        """The map holds fields of ``names`` only (``what`` it is, for the error): a
        :class:`SnapshotError` names the first other one."""
        other = sorted(set(self.data) - names)
        if other:
            raise SnapshotError(self._name(other[0]), f"not a field of {what} (those: "
                                f"{', '.join(sorted(names))})")

    def place(self, name: str, i: int,
              j: int | None = None) -> str:
        """The dotted place of item ``i`` (item ``j`` of it) of array ``name``."""
        return f"{self._name(name)}[{i}]" + ("" if j is None else f"[{j}]")


def integer(value: Any, field: str, lo: int = 0, hi: int = 2**53) -> int:
    """``value`` (at ``field``), an integer in ``lo .. hi``."""
    if type(value) is not int:
        raise SnapshotError(field, f"expected an integer, got {_kind(value)}")
    if not lo <= value <= hi:
        raise SnapshotError(field, f"{value} is outside {lo}..{hi}")
    return value


def number(value: Any, field: str, infinite: bool = False) -> float:
    """A float64 (an int is taken), finite unless ``infinite`` (then ±inf too, never NaN)."""
    if type(value) is int:
        return float(value)
    if type(value) is not float:
        raise SnapshotError(field, f"expected a number, got {_kind(value)}")
    if math.isnan(value) or (not infinite and math.isinf(value)):
        raise SnapshotError(field, "not a finite number")
    return float(value)


def boolean(value: Any, field: str) -> bool:
    """``value`` (at ``field``), true or false."""
    if type(value) is not bool:
        raise SnapshotError(field, f"expected true or false, got {_kind(value)}")
    return bool(value)


def string(value: Any, field: str) -> str:
    """``value`` (at ``field``), a string."""
    if type(value) is not str:
        raise SnapshotError(field, f"expected a string, got {_kind(value)}")
    return str(value)


def array(value: Any, field: str, width: int | None = None) -> Sequence[Any]:
    """``value`` (at ``field``), an array (of ``width`` items, if given)."""
    if type(value) not in (list, tuple):
        raise SnapshotError(field, f"expected an array, got {_kind(value)}")
    if width is not None and len(value) != width:
        raise SnapshotError(field, f"expected {width} items, got {len(value)}")
    return value  # type: ignore[no-any-return]  # a list or a tuple


def pose(values: Sequence[Any], field: str, offset: int = 0) -> Pose:
    """Three numbers (x m, y m, θ rad) from ``values`` (items ``offset`` .. ``offset`` + 2
    of the array at ``field``, for its name), as the model's tuple."""
    xs = values[offset:offset + 3] if offset else values
    if offset:
        array(values, field)
        if len(xs) != 3:
            raise SnapshotError(field, f"expected a pose at [{offset}..{offset + 2}]")
    else:
        xs = array(values, field, 3)
    return (number(xs[0], f"{field}[{offset}]"), number(xs[1], f"{field}[{offset + 1}]"),
            number(xs[2], f"{field}[{offset + 2}]"))


def plain(value: Any, field: str, depth: int = 1) -> Any:
    """``value`` if it is plain (what msgpack carries exactly; a number finite or ±inf),
    nested at most :data:`MAX_LAW_STATE_DEPTH` deep: a law's own state."""
    kind = type(value)
    if value is None or kind in (str, int, bool):
        return value
    if kind is float:
        return number(value, field, infinite=True)
    if depth > MAX_LAW_STATE_DEPTH:
        raise SnapshotError(field, f"nested deeper than {MAX_LAW_STATE_DEPTH} levels")
    if kind in (list, tuple):
        return [plain(v, f"{field}[{i}]", depth + 1) for i, v in enumerate(value)]
    if kind is dict:
        out = {}
        for k, v in value.items():
            if type(k) is not str:
                raise SnapshotError(field, f"a map key is {_kind(k)}, not a string")
            out[k] = plain(v, f"{field}.{k}", depth + 1)
        return out
    raise SnapshotError(field, f"{_kind(value)} is not a plain value")
