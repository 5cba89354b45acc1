"""World's contact check kept from tick to tick: Verlet lists of pairs and of clearances.

Each tick world needs the robot pairs whose discs overlap (centre distance < 2r)
and the smallest centre distance if it is below the run's minimum so far (the
bound :func:`~swarm.model.collision.robot_contacts` takes). Only pairs closer
than ``reach = max(2r, bound)`` matter. Robots move a little per tick, so the
pairs within ``reach + skin`` are listed once (the neighbour grid finds them)
and only those are measured, tick after tick, until some robot has moved
``skin / 2`` since the list was made (less the mean move of all: a formation that
moves as one keeps its gaps), or a robot has joined: a pair left out was
``reach + skin`` apart then, and two robots whose moves ``Δa``, ``Δb`` each differ
from a common ``c`` by less than ``skin / 2`` changed their gap by at most
``|Δa − Δb| ≤ |Δa − c| + |Δb − c| < skin`` (the triangle inequality), so they are
still farther apart than ``reach``; world's bound only falls, so ``reach`` does
too (a wider one makes the list again).
What it returns is therefore what a search of all pairs returns (contacts, and
the minimum whenever it is below the bound), bit for bit: each listed pair is
measured with ``math.hypot`` as the all-pairs loop does.

At a column of 65 robots in their slots, searching the grid every tick cost world
0.38 ms a tick, at 1,000 robots 2.6 ms (timeit); the list's figures are in
``docs/benchmarks.md`` (``tools/bench/bench_contacts.py``).
Up to :data:`~swarm.model.neighbours.GRID_FROM_ROBOTS` robots, and on the first
tick (no bound yet), the plain search runs instead.

:class:`ClearanceList` does the same for the obstacle cells: a robot's distance to
the nearest cell falls by at most what the robot moved since it was measured, so
a robot measured far from every cell is measured again only once it may have come
within the bound (at 17 robots, measuring each against the cells every tick was
the costliest part of world's check).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from swarm.model.collision import robot_contacts
from swarm.model.kinematics import Pose
from swarm.model.neighbours import (
    CELL_MARGIN,
    GRID_FROM_ROBOTS,
    HYPOT_ULPS,
    adjacent_pairs,
    closest_distance,
    pairs_closer_than,
)
from swarm.model.obstacles import ObstacleIndex
from swarm.model.tables import pose_arrays

#: How much farther than ``reach`` the list looks (m). A performance setting only:
#: the results are the same whatever its value. Robots of the paper's limits move
#: ≤ 0.03 m a tick; the list holds while every robot's move, less the swarm's mean
#: move, stays under half the skin: ≥ 8 ticks of two robots closing in at full
#: speed, indefinitely for a formation that moves as one. A wider skin lists more
#: pairs.
SKIN_M = 0.5
#: Slack for rounding in the moves measured (m): far above the error of a float64
#: difference of map coordinates, far below any distance that matters.
MOVE_SLACK_M = 1e-9


class ContactList:
    """The pairs that may come within ``reach`` before the list must be made again."""

    def __init__(self, skin_m: float = SKIN_M) -> None:
        self.skin_m = skin_m
        self.rebuilds = 0  # how often the list was made (for tests and benchmarks)
        self._ids: list[str] | None = None
        self._reach = 0.0  # the list holds every pair that may come closer than this
        self._origin = np.empty((0, 2))  # where the robots were when it was made
        self._a = np.empty(0, dtype=np.int64)
        self._b = np.empty(0, dtype=np.int64)

    def contacts(self, poses: Mapping[str, Pose], radius: float,
                 below_m: float) -> tuple[list[tuple[str, str]], float]:
        """:func:`~swarm.model.collision.robot_contacts` of ``poses`` (same contacts,
        same minimum when it is below ``below_m``), from the list when it still holds."""
        n = len(poses)
        if n <= GRID_FROM_ROBOTS or not math.isfinite(below_m):
            self._ids = None
            return robot_contacts(poses, radius, below_m)
        # (x, y, θ) each: a pose of another length makes the reshape fail, not misalign
        ids, xyt = pose_arrays(poses)
        xy = xyt[:, :2]
        reach = max(2.0 * radius, below_m)
        if ids != self._ids or reach > self._reach or not self._holds(xy):
            self._make(ids, xy, reach)
        a, b = self._a, self._b
        dist = np.hypot(xy[b, 0] - xy[a, 0], xy[b, 1] - xy[a, 1])
        contact = [(ids[i], ids[j])
                   for i, j in pairs_closer_than(xy, a, b, dist, 2.0 * radius)]
        return contact, closest_distance(xy, a, b, dist)

    def _holds(self, xy: np.ndarray) -> bool:
        """No two robots can have closed in by ``skin`` since the list was made: every
        move differs from the mean move by less than half of it."""
        move = xy - self._origin
        # any common move serves; the mean is close to all (np.mean's own, without its
        # Python wrapper: a fifth of world's contact check at 65 robots)
        off = move - move.sum(axis=0) / len(move)
        return 2.0 * float(np.hypot(off[:, 0], off[:, 1]).max()) + MOVE_SLACK_M < self.skin_m

    def _make(self, ids: list[str], xy: np.ndarray, reach: float) -> None:
        look = reach + self.skin_m
        a, b, dist = adjacent_pairs(xy, look * CELL_MARGIN)
        keep = dist < look * HYPOT_ULPS  # one left out is ≥ look apart (hypot's ulp)
        self._ids, self._origin, self._reach = ids, xy, reach
        self._a, self._b = a[keep], b[keep]
        self.rebuilds += 1


class ClearanceList:
    """Per robot, a lower bound of its distance to the nearest obstacle cell, and where
    it was measured: for one map (world's cells never change)."""

    def __init__(self) -> None:
        self.measured = 0  # robots measured against the cells so far (tests, benchmarks)
        self._bound: dict[str, tuple[float, float, float]] = {}  # robot -> (x, y, bound)
        # above GRID_FROM_ROBOTS robots, the same as arrays in the robots' order (NaN:
        # not measured yet)
        self._ids: list[str] = []
        self._bounds = np.empty((0, 3))

    def gaps(self, poses: Mapping[str, Pose], obstacles: ObstacleIndex, radius: float,
             below_m: float) -> dict[str, float]:
        """:func:`~swarm.model.collision.obstacle_gaps`: the gap (m) between each robot's
        disc and the nearest cell, for exactly the robots whose gap is below
        ``max(below_m, 0)``, each measured as that function measures it."""
        if not len(obstacles):
            return {}
        limit = max(below_m, 0.0) + radius
        far = limit + MOVE_SLACK_M
        if len(poses) > GRID_FROM_ROBOTS:
            return self._gaps_all(poses, obstacles, radius, limit, far)
        bound, hypot = self._bound, math.hypot
        gaps: dict[str, float] = {}
        for robot, pose in poses.items():
            x, y = pose[0], pose[1]
            known = bound.get(robot)
            if known is not None and known[2] - hypot(x - known[0], y - known[1]) >= far:
                continue  # farther than the limit from every cell still
            d = obstacles.distance_below(x, y, limit)  # exact below the limit, else ≥ it
            self.measured += 1
            if d < limit:
                gaps[robot] = d - radius
            bound[robot] = (x, y, d if d < math.inf else limit)
        return gaps

    def _gaps_all(self, poses: Mapping[str, Pose], obstacles: ObstacleIndex, radius: float,
                  limit: float, far: float) -> dict[str, float]:
        """:meth:`gaps` with the bounds as arrays: numpy finds the robots that may have
        come within the limit (numpy's hypot, with a margin wider than the ulp it may be
        off by), and those are measured as robot by robot."""
        ids, xyt = pose_arrays(poses)
        if ids != self._ids:  # robots joined: keep the bounds of those known
            known = dict(zip(self._ids, self._bounds.tolist(), strict=True))
            nan = [math.nan] * 3
            self._bounds = np.array([known.get(r, nan) for r in ids],
                                    dtype=np.float64).reshape(len(ids), 3)
            self._ids = list(ids)
        b = self._bounds
        moved = np.hypot(xyt[:, 0] - b[:, 0], xyt[:, 1] - b[:, 1])
        still_far = b[:, 2] - moved >= far + MOVE_SLACK_M  # False where NaN: not measured
        gaps: dict[str, float] = {}
        for k in np.flatnonzero(~still_far).tolist():
            x, y = float(xyt[k, 0]), float(xyt[k, 1])
            d = obstacles.distance_below(x, y, limit)  # exact below the limit, else ≥ it
            self.measured += 1
            if d < limit:
                gaps[ids[k]] = d - radius
            b[k] = (x, y, d if d < math.inf else limit)
        return gaps
