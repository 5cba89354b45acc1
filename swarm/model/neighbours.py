"""Neighbour search on a uniform grid: who is near whom, without looking at all pairs.

The robot–robot terms of Algorithm 1 (repulsion inside ε0) and the contact check
(discs closer than 2r) only concern robots near each other, but a plain loop
looks at every pair: O(N²) per tick. :class:`NeighbourGrid` buckets the robots by
square cells of side ``cell_m`` ≥ the radius asked for, so the robots within that
radius of a point are among the 3 × 3 cells round it.

Results are returned **in the order the robots were given**, so a sum over them
(the repulsion of eq. 20) adds the same terms in the same order as the loop over
all robots did, and skips the same ones (those beyond ε0 add nothing there
either): the forces are equal bit for bit, and so are the runs (a property test
and the behaviour fixture hold it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from swarm.model.kinematics import Pose
from swarm.model.posetable import PoseTable

Cell = tuple[int, int]

#: From how many robots on the grid pays (measured: tools/bench/bench_neighbours.py;
#: at 16 followers it costs 1.6x the plain loop, at 64 it saves 1.4x). Below it the
#: callers loop over everyone; the results are equal either way.
GRID_FROM_ROBOTS = 40


class NeighbourGrid:
    """The robots of ``poses`` bucketed by cells of ``cell_m`` (m)."""

    def __init__(self, poses: Mapping[str, Pose], cell_m: float) -> None:
        self.cell_m = cell_m
        self.ids = list(poses)
        self.poses = [poses[r] for r in self.ids]
        self.cells: dict[Cell, list[int]] = {}
        for i, p in enumerate(self.poses):
            self.cells.setdefault(self._cell(p[0], p[1]), []).append(i)
        self._blocks: dict[Cell, list[int]] = {}  # near()'s answer, per cell asked

    def _cell(self, x: float, y: float) -> Cell:
        return math.floor(x / self.cell_m), math.floor(y / self.cell_m)

    def near(self, x: float, y: float) -> list[int]:
        """Indices (in the order given) of every robot within ``cell_m`` of (x, y), and
        maybe some a little farther; never one that is closer and missing.

        The answer is that of the 3 × 3 cells round (x, y)'s cell, so it is built once
        per cell and shared by every point in it (do not change the list).
        """
        cell = self._cell(x, y)
        found = self._blocks.get(cell)
        if found is None:
            cx, cy = cell
            found = []
            for i in range(cx - 1, cx + 2):
                for j in range(cy - 1, cy + 2):
                    found += self.cells.get((i, j), ())
            found.sort()
            self._blocks[cell] = found
        return found

    def others_near(self, robot: str, x: float, y: float) -> list[Pose]:
        """The poses of the robots but ``robot`` that :meth:`near` finds, in order."""
        ids, poses = self.ids, self.poses
        return [poses[i] for i in self.near(x, y) if ids[i] != robot]


#: The grid last built, and the poses it was built from: every controller that is
#: handed the same poses object in a tick (the in-process run) shares one grid.
_last: tuple[object, float, NeighbourGrid] | None = None
#: The poses object last scanned without a grid (see :func:`others_near`).
_scanned: object = None


def grid_of(poses: Mapping[str, Pose], cell_m: float) -> NeighbourGrid:
    """The grid of ``poses`` (built once per poses object and cell size)."""
    global _last
    if _last is not None and _last[0] is poses and _last[1] == cell_m:
        return _last[2]
    grid = NeighbourGrid(poses, cell_m)
    _last = (poses, cell_m, grid)
    return grid


def others_near(poses: Mapping[str, Pose], robot: str, x: float, y: float,
                radius_m: float) -> list[Pose]:
    """The poses but ``robot``'s whose |dx| and |dy| from (x, y) are ≤ ``radius_m``, or
    those :meth:`NeighbourGrid.others_near` finds: both hold every robot within
    ``radius_m`` (hypot(dx, dy) ≥ |dx|), **in the order given**, so a sum over them
    (eq. 20) is the same bit for bit.

    A grid pays only when it is asked many times: the first query on a poses
    object scans them (a process that runs one controller asks once a tick:
    building a grid of 128 robots for one query cost 4× the scan), a second
    query on the same object builds the grid, and every later one shares it
    (the in-process run hands one poses object to every controller of the tick).
    A :class:`~swarm.model.posetable.PoseTable` (a decoded clock) answers with the
    same box test over its flat floats: the same robots in the same order.
    """
    global _scanned
    if type(poses) is PoseTable:
        return poses.others_near(robot, x, y, radius_m)
    if _scanned is poses:  # asked again: the grid (built once, then shared)
        return grid_of(poses, radius_m).others_near(robot, x, y)
    _scanned = poses
    return [p for r, p in poses.items()
            if -radius_m <= p[0] - x <= radius_m and -radius_m <= p[1] - y <= radius_m
            and r != robot]


def all_others(poses: Mapping[str, Pose], robot: str) -> list[Pose]:
    """Every pose but ``robot``'s, in the order given."""
    if type(poses) is PoseTable:
        return poses.others(robot)
    return [p for r, p in poses.items() if r != robot]


def pairs_within(poses: Mapping[str, Sequence[float]], limit_m: float, cell_m: float,
                 below_m: float = math.inf) -> tuple[list[tuple[str, str]], float]:
    """Pairs closer than ``limit_m`` (≤ ``cell_m``), in the order (a, b) with a given
    first, and the smallest centre distance of all pairs (m) **if it is below**
    ``below_m`` (otherwise some distance ≥ ``below_m``; inf for < 2 robots).

    A caller that keeps a running minimum passes it as ``below_m``: ``min(below_m,
    result)`` is then exact, and a swarm whose robots are all farther apart than
    ``cell_m`` is searched again on a grid of ``below_m`` instead of by all pairs
    (which at 1,000 robots cost 0.5 M distances a tick).
    """
    ids = list(poses)
    pts = [(poses[r][0], poses[r][1]) for r in ids]
    contact: list[tuple[str, str]] = []
    best = math.inf
    hypot = math.hypot
    if len(pts) > 1:
        a_idx, b_idx, dist = _adjacent_pairs(pts, cell_m)
        # numpy's hypot may differ from math.hypot in the last bit: numpy picks the
        # pairs near the minimum and the limit, math.hypot gives their exact distance
        if len(dist):
            near_min = dist <= dist.min() * HYPOT_ULPS
            for i, j in zip(a_idx[near_min].tolist(), b_idx[near_min].tolist(), strict=True):
                best = min(best, hypot(pts[j][0] - pts[i][0], pts[j][1] - pts[i][1]))
        near_limit = dist < limit_m * HYPOT_ULPS
        for i, j in zip(a_idx[near_limit].tolist(), b_idx[near_limit].tolist(), strict=True):
            if hypot(pts[j][0] - pts[i][0], pts[j][1] - pts[i][1]) < limit_m:
                contact.append((ids[i], ids[j]))
    if best > cell_m and len(ids) > 1:  # the closest pair may be farther apart: look
        # (a bound of the closest pair's distance: the closest pair seen, else any)
        seen = best if best < math.inf else \
            math.hypot(pts[1][0] - pts[0][0], pts[1][1] - pts[0][1])
        bound = min(below_m, seen)
        if bound > cell_m:  # a grid of cells of the bound misses no pair closer than it
            for a, near in _cell_neighbours(pts, bound):
                ax, ay = pts[a]
                for b in near:
                    bound = min(bound, hypot(pts[b][0] - ax, pts[b][1] - ay))
            best = bound
    return contact, best


#: A relative margin wider than numpy's and math's hypot can differ by (≤ 1 ulp each).
HYPOT_ULPS = 1.0 + 1e-12
#: (dx, dy) of the cells after a cell: with it, each pair of adjacent cells once.
_HALF_NEIGHBOURHOOD = ((0, 1), (1, -1), (1, 0), (1, 1))


def _adjacent_pairs(pts: Sequence[tuple[float, float]], cell_m: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every pair (a, b), a < b, of points in the same or adjacent cells of side
    ``cell_m`` (the pairs :func:`_cell_neighbours` gives, and so every pair closer
    than ``cell_m``), sorted, with numpy's centre distance of each.

    Vectorised over the pairs: at 1,000 robots the loop over each one's 3 × 3 cells
    was the costliest step of world's tick.
    """
    xy = np.array(pts, dtype=float)
    n = len(xy)
    cx = np.floor(xy[:, 0] / cell_m).astype(np.int64)  # the cells math.floor gives
    cy = np.floor(xy[:, 1] / cell_m).astype(np.int64)
    width = int(cy.max() - cy.min()) + 3  # a column of cells, and one either side
    key = (cx - cx.min()) * width + (cy - cy.min() + 1)
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    here = np.arange(n)
    starts = [here + 1]  # the points after it in its own cell
    ends = [np.searchsorted(sorted_key, sorted_key, "right")]
    for dx, dy in _HALF_NEIGHBOURHOOD:
        other = sorted_key + (dx * width + dy)
        starts.append(np.searchsorted(sorted_key, other, "left"))
        ends.append(np.searchsorted(sorted_key, other, "right"))
    lo, hi = np.concatenate(starts), np.concatenate(ends)
    counts = np.maximum(hi - lo, 0)
    total = int(counts.sum())
    first = np.repeat(np.tile(here, len(starts)), counts)
    offset = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    p, q = order[first], order[np.repeat(lo, counts) + offset]
    a, b = np.minimum(p, q), np.maximum(p, q)
    by_pair = np.lexsort((b, a))
    a, b = a[by_pair], b[by_pair]
    dist = np.hypot(xy[b, 0] - xy[a, 0], xy[b, 1] - xy[a, 1])
    return a, b, dist


def _cell_neighbours(pts: Sequence[tuple[float, float]], cell_m: float
                     ) -> list[tuple[int, list[int]]]:
    """For each point a, the points b > a in the 3 × 3 cells of side ``cell_m`` round
    it: every pair closer than ``cell_m`` is among them, with some farther ones."""
    cells: dict[Cell, list[int]] = {}
    floor = math.floor
    for i, (x, y) in enumerate(pts):
        cells.setdefault((floor(x / cell_m), floor(y / cell_m)), []).append(i)
    out: list[tuple[int, list[int]]] = []
    for (cx, cy), members in cells.items():
        block: list[int] = []
        for i in range(cx - 1, cx + 2):
            for j in range(cy - 1, cy + 2):
                block += cells.get((i, j), ())
        for a in members:
            out.append((a, [b for b in block if b > a]))
    return out
