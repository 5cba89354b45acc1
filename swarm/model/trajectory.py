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
    """The poses of every tick recorded, by robot in the order they came, and (if
    given) the command each robot's controller sent for that tick."""

    def __init__(self) -> None:
        self.robot_ids: list[str] = []
        self.ticks: list[int] = []
        self.times_s: list[float] = []
        self._rows: list[np.ndarray] = []
        self._commands: list[np.ndarray] = []

    def record(self, tick: int, t: float, poses: Mapping[str, Pose]) -> None:
        """The poses of ``tick`` at sim time ``t`` (s) (every robot of the run then, in
        world's order)."""
        ids = self.robot_ids
        if len(poses) != len(ids):  # robots joined (checked then: no cost a tick)
            known = set(ids)
            ids.extend(r for r in poses if r not in known)
            if list(poses) != ids:
                raise ValueError("a tick's robots must be the last tick's and those that "
                                 "joined since, in the order world holds them")
        n = len(poses)
        self.ticks.append(tick)
        self.times_s.append(t)
        self._rows.append(np.fromiter(itertools.chain.from_iterable(poses.values()),
                                      dtype=np.float64, count=3 * n))

    def record_commands(self, commands: Mapping[str, tuple[float, float]]) -> None:
        """The commands (v m/s, ω rad/s) sent for the tick recorded last, by robot (a
        robot without one: NaN)."""
        nan = (np.nan, np.nan)
        n = len(self._rows[-1]) // 3
        row = np.fromiter(itertools.chain.from_iterable(
            commands.get(r, nan) for r in self.robot_ids[:n]), dtype=np.float64, count=2 * n)
        self._commands.extend([np.full(0, np.nan)] * (len(self._rows) - 1 - len(self._commands)))
        self._commands.append(row)

    def __len__(self) -> int:
        return len(self._rows)

    def array(self) -> np.ndarray:
        """ticks × robots × 3 (x m, y m, θ rad); NaN where a robot was not there yet."""
        return self._padded(self._rows, 3)

    def commands(self) -> np.ndarray:
        """ticks × robots × 2 (v m/s, ω rad/s) sent for each tick; NaN where none was."""
        rows = self._commands + [np.full(0, np.nan)] * (len(self._rows) - len(self._commands))
        return self._padded(rows, 2)

    def _padded(self, rows: list[np.ndarray], width: int) -> np.ndarray:
        out = np.full((len(rows), len(self.robot_ids), width), np.nan)
        for k, row in enumerate(rows):
            out[k, : len(row) // width] = row.reshape(-1, width)
        return out
