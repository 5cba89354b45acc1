"""Every robot's pose of a tick as one array: what a controller reads from a clock.

A clock carries the poses of all N robots, and every controller process decodes
it once a tick. As a map of N ids to N three-element arrays, msgpack built 4N
Python objects a tick in each of them, which at 128 followers was most of a
follower's decode cost. :class:`PoseTable` keeps the ids as a tuple and the poses
as one read-only (N, 3) float64 array (the clock's ``xyt`` bytes, not copied): a
controller looks up its own pose and the leader's, and asks
:meth:`PoseTable.others_near` for the robots near it, which one vectorised test
answers.

It is a ``Mapping[str, Pose]`` like the dict the in-process run hands its
controllers, and every answer is the dict's bit for bit: a pose is the same
three float64 values, :meth:`others_near` keeps the robots the box test
``-r <= x_j - x <= r and -r <= y_j - y <= r`` of
:func:`swarm.model.neighbours.others_near` keeps (the subtraction and the
comparisons are the same IEEE operations in numpy), in the same order.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

import numpy as np
import numpy.typing as npt

from swarm.model.kinematics import Pose

#: The array layout of a table's bytes: little-endian float64, x, y, θ per robot.
DTYPE = np.dtype("<f8")


class PoseTable(Mapping[str, Pose]):
    """Robot ``ids[i]`` is at ``xyt[i] = (x m, y m, θ rad)``; read-only."""

    __slots__ = ("_index", "ids", "xyt")

    def __init__(self, ids: tuple[str, ...], xyt: npt.NDArray[np.float64],
                 index: dict[str, int] | None = None) -> None:
        """``xyt``: shape (len(ids), 3); ``index``: id -> row, if the caller has it
        (ids must be distinct)."""
        self.ids = ids
        self.xyt = xyt
        self._index = index if index is not None else {r: i for i, r in enumerate(ids)}

    @classmethod
    def of(cls, poses: Mapping[str, Pose]) -> PoseTable:
        """The table of a map of poses, in its order."""
        ids = tuple(poses)
        xyt = np.array([poses[r] for r in ids], dtype=DTYPE).reshape(len(ids), 3)
        xyt.flags.writeable = False
        return cls(ids, xyt)

    @classmethod
    def from_bytes(cls, ids: tuple[str, ...], data: bytes,
                   index: dict[str, int] | None = None) -> PoseTable:
        """The table of ``data`` (24 bytes per id, :data:`DTYPE`), without copying it
        (so read-only); ``index`` as in the constructor."""
        return cls(ids, np.frombuffer(data, dtype=DTYPE).reshape(len(ids), 3), index)

    def to_bytes(self) -> bytes:
        """The poses as :data:`DTYPE` bytes, robot after robot."""
        return self.xyt.astype(DTYPE, copy=False).tobytes()

    def first_non_finite(self) -> tuple[int, int] | None:
        """(row, column) of the first NaN or ±inf, None if every value is finite."""
        finite = np.isfinite(self.xyt)
        if finite.all():
            return None
        row, col = (int(i) for i in np.argwhere(~finite)[0])
        return row, col

    def __getitem__(self, robot: str) -> Pose:
        x, y, theta = self.xyt[self._index[robot]].tolist()
        return (x, y, theta)

    def __contains__(self, robot: object) -> bool:
        return robot in self._index

    def __iter__(self) -> Iterator[str]:
        return iter(self.ids)

    def __len__(self) -> int:
        return len(self.ids)

    def as_dict(self) -> dict[str, Pose]:
        """The poses as a plain dict, in order."""
        return {r: (p[0], p[1], p[2]) for r, p in zip(self.ids, self.xyt.tolist(), strict=True)}

    def others(self, robot: str) -> list[Pose]:
        """Every pose but ``robot``'s, in order."""
        return [(p[0], p[1], p[2]) for r, p in zip(self.ids, self.xyt.tolist(), strict=True)
                if r != robot]

    def others_near(self, robot: str, x: float, y: float, radius_m: float) -> list[Pose]:
        """The poses but ``robot``'s whose |x_j − x| and |y_j − y| are ≤ ``radius_m``,
        in order (the box of :func:`swarm.model.neighbours.others_near`)."""
        off = np.abs(self.xyt[:, :2] - (x, y))
        inside = (off[:, 0] <= radius_m) & (off[:, 1] <= radius_m)
        me = self._index.get(robot)
        if me is not None:
            inside[me] = False
        return [(p[0], p[1], p[2]) for p in self.xyt[inside].tolist()]
