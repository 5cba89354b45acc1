"""Mappings that carry their arrays: world's poses and a tick's commands.

World, the followers' batch, the metrics and the contact check all read every
robot's pose each tick, and at 10,000 robots turning a dict of tuples into an array
cost a few milliseconds each time, half a dozen times a tick. A :class:`PoseDict`
(world's poses) makes its array once and keeps it until a pose changes; a
:class:`CommandDict` (the commands the in-process run hands world, and what world
applied) is made from arrays and keeps them. To everyone else they are mappings;
what the arrays hold is what the dict holds, float for float.
"""

from __future__ import annotations

from collections.abc import ItemsView, Iterator, Mapping
from itertools import chain
from typing import TYPE_CHECKING, Any

from swarm.model.kinematics import Pose

if TYPE_CHECKING:  # numpy is imported where it is used (a controller's decode needs none)
    import numpy as np

#: (v m/s, ω rad/s)
Command = tuple[float, float]


class _Kept(dict[str, Any]):
    """A dict that forgets the arrays made of it (:meth:`_forget`) on any change."""

    __slots__ = ()

    def _forget(self) -> None:
        raise NotImplementedError

    def __setitem__(self, key: str, value: Any) -> None:
        self._forget()
        super().__setitem__(key, value)

    def __delitem__(self, key: str) -> None:
        self._forget()
        super().__delitem__(key)

    def update(self, *args: Any, **kwargs: Any) -> None:
        self._forget()
        super().update(*args, **kwargs)

    def pop(self, *args: Any) -> Any:
        self._forget()
        return super().pop(*args)

    def popitem(self) -> tuple[str, Any]:
        self._forget()
        return super().popitem()

    def setdefault(self, key: str, default: Any = None) -> Any:
        self._forget()
        return super().setdefault(key, default)

    def clear(self) -> None:
        self._forget()
        super().clear()

    def __ior__(self, other: Any) -> _Kept:  # type: ignore[override,misc]  # dict's is generic in its own key/value types; this one keeps them
        self.update(other)
        return self


class PoseDict(_Kept):
    """World's poses, id -> (x, y, θ), which keep their arrays once made (:func:`
    pose_arrays`) until they change. :meth:`set_all` sets every pose and its arrays at
    once (world's step)."""

    __slots__ = ("_arrays",)

    def __init__(self, *args: Any, **kwargs: Pose) -> None:
        super().__init__(*args, **kwargs)
        self._arrays: tuple[list[str], np.ndarray] | None = None

    def _forget(self) -> None:
        self._arrays = None

    def set_all(self, ids: list[str], xyt: np.ndarray) -> None:
        """Every pose of ``ids`` from the rows of ``xyt`` (N × 3); the arrays kept when
        ``ids`` are all its robots, in its order."""
        dict.update(self, zip(ids, map(tuple, xyt.tolist()), strict=True))
        xyt.setflags(write=False)
        self._arrays = (ids, xyt) if len(ids) == len(self) and ids == list(self) else None


def pose_arrays(poses: Mapping[str, Pose]) -> tuple[list[str], np.ndarray]:
    """(the ids in order, N × 3 of their x, y, θ) of ``poses``: a :class:`PoseDict`'s
    kept arrays, a mapping's own (its ``own_arrays()``: a clock's
    :class:`~swarm.model.posetable.PoseTable`, from its floats in one call, not a
    lookup a robot), else made (read-only: they may be shared)."""
    if type(poses) is PoseDict:
        kept = poses._arrays
        if kept is not None:
            return kept
    own = getattr(type(poses), "own_arrays", None)
    if own is not None:  # a mapping over a run of floats already (a clock's PoseTable)
        arrays: tuple[list[str], np.ndarray] = own(poses)
        return arrays
    import numpy as np

    n = len(poses)
    xyt = np.fromiter(chain.from_iterable(poses.values()), np.float64, 3 * n).reshape(n, 3)
    xyt.setflags(write=False)
    ids = list(poses)
    if type(poses) is PoseDict:
        poses._arrays = (ids, xyt)
    return ids, xyt


class CommandDict(Mapping[str, Command]):
    """Commands by robot, (v m/s, ω rad/s), read-only, made from the arrays ``ids``,
    ``v``, ``w`` that it keeps (the in-process run's commands, what world applied): a
    command becomes a tuple only when asked for (at 10,000 robots, a dict of them cost
    a millisecond and a half to make, twice a tick, for readers of the arrays)."""

    __slots__ = ("_index", "ids", "v", "w")

    def __init__(self, ids: list[str], v: np.ndarray, w: np.ndarray) -> None:
        v.setflags(write=False)
        w.setflags(write=False)
        self.ids, self.v, self.w = ids, v, w
        self._index: dict[str, int] | None = None

    def _at(self) -> dict[str, int]:
        if self._index is None:
            self._index = {r: k for k, r in enumerate(self.ids)}
        return self._index

    def __getitem__(self, robot: str) -> Command:
        k = self._at()[robot]
        return (float(self.v[k]), float(self.w[k]))

    def __contains__(self, robot: object) -> bool:
        return robot in self._at()

    def __iter__(self) -> Iterator[str]:
        return iter(self.ids)

    def __len__(self) -> int:
        return len(self.ids)

    def items(self) -> ItemsView[str, Command]:
        """Every (robot, command), in order (made at once)."""
        return dict(zip(self.ids, zip(self.v.tolist(), self.w.tolist(), strict=True),
                        strict=True)).items()

    def arrays_for(self, ids: list[str]) -> tuple[np.ndarray, np.ndarray] | None:
        """(v, ω) of ``ids`` if they are its robots in its order, else None."""
        if ids is self.ids or (len(ids) == len(self.ids) and ids == self.ids):
            return self.v, self.w
        return None
