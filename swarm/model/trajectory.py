"""Every tick's poses of a run, as one array: ticks × robots × (x, y, θ).

A run's robots only grow: the leader and the followers from tick 0, a joiner from
the tick it joins (a parked robot stays, held still). So the robots of a tick are
the robots of the tick before plus those that joined, in the order world holds
them, and a tick's row is one flat float64 block of its robots' poses. A robot
that was not there yet has NaN in the array for the ticks before it came.

Structure of arrays: one block a tick, no object per robot or per tick; the
block is built from the poses in one ``numpy.fromiter`` (floats are copied, not
recomputed: the array holds exactly the poses the lockstep had).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping

import numpy as np

from swarm.model.kinematics import Pose


class TrajectoryRecorder:
    """The poses of every tick recorded, by robot in the order they came."""

    def __init__(self) -> None:
        self.robot_ids: list[str] = []
        self.ticks: list[int] = []
        self._rows: list[np.ndarray] = []

    def record(self, tick: int, poses: Mapping[str, Pose]) -> None:
        """The poses of ``tick`` (every robot of the run then, in world's order)."""
        ids = self.robot_ids
        if len(poses) != len(ids):
            known = set(ids)
            ids.extend(r for r in poses if r not in known)
        if len(ids) != len(poses) or (ids and next(reversed(poses)) != ids[-1]):
            raise ValueError("a tick's robots must be the last tick's and those that "
                             "joined since, in the order world holds them")
        n = len(poses)
        self.ticks.append(tick)
        self._rows.append(np.fromiter(itertools.chain.from_iterable(poses.values()),
                                      dtype=np.float64, count=3 * n))

    def __len__(self) -> int:
        return len(self._rows)

    def array(self) -> np.ndarray:
        """ticks × robots × 3 (x m, y m, θ rad); NaN where a robot was not there yet."""
        out = np.full((len(self._rows), len(self.robot_ids), 3), np.nan)
        for k, row in enumerate(self._rows):
            out[k, : len(row) // 3] = row.reshape(-1, 3)
        return out
