"""Every robot's pose of a tick as one flat run of floats: what a controller reads
from a clock.

A clock carries the poses of all N robots, and every controller process decodes
it once a tick. As a map of N ids to N three-element arrays, msgpack built 4N
Python objects a tick in each of them, most of a follower's decode cost at 128
followers. The clock now carries the poses as one bin of little-endian float64
(x, y, θ per robot); :class:`PoseTable` keeps the ids as a tuple and the poses as
the flat tuple of floats ``struct`` unpacks from it (one C call). A controller
looks up its own pose and the leader's (a slice) and asks
:meth:`PoseTable.others_near` for the robots near it.

It is a ``Mapping[str, Pose]`` like the dict the in-process run hands its
controllers, and every answer is the dict's bit for bit: a pose is the same
three float64 values, :meth:`others_near` keeps the robots the box test
``-r <= x_j - x <= r and -r <= y_j - y <= r`` of
:func:`swarm.model.neighbours.others_near` keeps, in the same order.
(numpy was tried first: its per-call cost made a clock of 10 robots 2.3× dearer
to read, and in a follower process of a 128-robot swarm, with cold caches, its
box test cost more than this loop; ``tools/bench/bench_messages.py``.)
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING

from swarm.model.kinematics import Pose
from swarm.model.tables import PoseDict, pose_arrays

if TYPE_CHECKING:  # numpy is imported where it is used (a controller's decode needs none)
    import numpy as np

#: Bytes per robot in a clock's ``xyt``: x, y, θ as little-endian float64.
BYTES_PER_POSE = 24


def unpack_xyt(count: int, data: bytes) -> tuple[float, ...]:
    """The 3 × ``count`` floats of a clock's ``xyt``; ``struct.error`` unless ``data``
    holds exactly :data:`BYTES_PER_POSE` × ``count`` bytes."""
    return struct.unpack(f"<{3 * count}d", data)


class PoseTable(Mapping[str, Pose]):
    """Robot ``ids[i]`` is at ``flat[3i:3i + 3] = (x m, y m, θ rad)``; read-only."""

    __slots__ = ("_arrays", "_index", "flat", "ids")

    def __init__(self, ids: tuple[str, ...], flat: tuple[float, ...],
                 index: dict[str, int] | None = None) -> None:
        """``flat``: 3 values per id; ``index``: id -> position in ``ids``, if the caller
        has it (ids must be distinct)."""
        self.ids = ids
        self.flat = flat
        self._index = index if index is not None else {r: i for i, r in enumerate(ids)}
        self._arrays: tuple[list[str], np.ndarray] | None = None

    @classmethod
    def from_bytes(cls, ids: tuple[str, ...], data: bytes,
                   index: dict[str, int] | None = None) -> PoseTable:
        """The table of ``data`` (:data:`BYTES_PER_POSE` per id); ``struct.error``
        unless it holds exactly that many bytes."""
        return cls(ids, unpack_xyt(len(ids), data), index)

    @staticmethod
    def pack(poses: Mapping[str, Pose]) -> bytes:
        """The ``xyt`` bytes of ``poses``, in their order (world's: from their array)."""
        if type(poses) is PoseDict:
            return pose_arrays(poses)[1].astype("<f8").tobytes()
        return struct.pack(f"<{3 * len(poses)}d", *(v for p in poses.values() for v in p))

    def own_arrays(self) -> tuple[list[str], np.ndarray]:
        """:func:`~swarm.model.tables.pose_arrays` of the table: the ids and the N × 3
        array of ``flat`` (made once, read-only), the floats the mapping gives."""
        if self._arrays is None:
            import numpy as np

            xyt = np.array(self.flat, dtype=np.float64).reshape(len(self.ids), 3)
            xyt.setflags(write=False)
            self._arrays = (list(self.ids), xyt)
        return self._arrays

    def first_non_finite(self) -> tuple[int, int] | None:
        """(robot position, 0 x / 1 y / 2 θ) of the first NaN or ±inf, None if every
        value is finite."""
        total = sum(self.flat)
        if total - total == 0.0:  # False for inf and NaN (a finite sum may overflow:
            return None           # then the values are looked at one by one)
        for k, v in enumerate(self.flat):
            if not math.isfinite(v):
                return divmod(k, 3)
        return None

    def __getitem__(self, robot: str) -> Pose:
        k = 3 * self._index[robot]
        v = self.flat
        return (v[k], v[k + 1], v[k + 2])

    def __contains__(self, robot: object) -> bool:
        return robot in self._index

    def __iter__(self) -> Iterator[str]:
        return iter(self.ids)

    def __len__(self) -> int:
        return len(self.ids)

    def as_dict(self) -> dict[str, Pose]:
        """The poses as a plain dict, in order."""
        v = self.flat
        return {r: (v[3 * i], v[3 * i + 1], v[3 * i + 2]) for i, r in enumerate(self.ids)}

    def near_items(self, robot: str, x: float, y: float, radius_m: float
                   ) -> list[tuple[str, Pose]]:
        """(id, pose) of :meth:`others_near`'s robots, in order."""
        me = 3 * self._index.get(robot, -1)
        v, r, ids = self.flat, radius_m, self.ids
        return [(ids[k // 3], (v[k], v[k + 1], v[k + 2])) for k in range(0, len(v), 3)
                if -r <= v[k] - x <= r and -r <= v[k + 1] - y <= r and k != me]

    def others_near(self, robot: str, x: float, y: float, radius_m: float) -> list[Pose]:
        """The poses but ``robot``'s whose |x_j − x| and |y_j − y| are ≤ ``radius_m``,
        in order (the box of :func:`swarm.model.neighbours.others_near`)."""
        me = 3 * self._index.get(robot, -1)
        v, r = self.flat, radius_m
        return [(v[k], v[k + 1], v[k + 2]) for k in range(0, len(v), 3)
                if -r <= v[k] - x <= r and -r <= v[k + 1] - y <= r and k != me]

