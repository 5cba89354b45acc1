"""Neighbour search on a uniform grid: who is near whom, without looking at all pairs.

The robot–robot terms of Algorithm 1 (repulsion inside ε0) and the contact check
(discs closer than 2r) only concern robots near each other, but a plain loop
looks at every pair: O(N²) per tick. The robots are bucketed by square cells of
side ≥ the radius asked for, so the robots within that radius of a point are among
the 3 × 3 cells round it; numpy pairs them up for every robot at once.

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

#: From how many robots on the grid pays (measured: tools/bench/bench_neighbours.py;
#: at 16 followers it costs 1.6x the plain loop, at 64 it saves 1.4x). Up to it, a
#: dict's callers loop over everyone; the results are equal either way.
GRID_FROM_ROBOTS = 40


class NeighbourGrid:
    """For each robot of ``poses``, the others whose |dx| and |dy| from it are both
    ≤ ``cell_m`` (m), in the order given: what :func:`others_near`'s scan finds for
    it, found for every robot at once (numpy, on a grid of cells a hair wider than
    ``cell_m``, so that rounding never puts such a pair two cells apart).

    At 1,000 robots, building each robot's list from its 3 × 3 cells in Python cost
    more than anything else a follower does in a tick.
    """

    def __init__(self, poses: Mapping[str, Pose], cell_m: float) -> None:
        self.cell_m = cell_m
        self.ids = list(poses)
        self.poses = [poses[r] for r in self.ids]
        self.index = {r: k for k, r in enumerate(self.ids)}
        n = len(self.ids)
        xy = np.array([(p[0], p[1]) for p in self.poses], dtype=float).reshape(n, 2)
        me, other = box_pairs(xy, cell_m)
        self._partners: list[int] = other.tolist()
        self._bounds: list[int] = me.searchsorted(np.arange(n + 1)).tolist()

    def ids_near(self, robot: str, x: float, y: float) -> list[str]:
        """The ids of :meth:`others_near`'s poses, in order."""
        k = self.index.get(robot)
        poses = self.poses
        if k is not None and poses[k][0] == x and poses[k][1] == y:
            ids = self.ids
            return [ids[m] for m in self._partners[self._bounds[k]:self._bounds[k + 1]]]
        r = self.cell_m
        return [q for q, p in zip(self.ids, poses, strict=True)
                if -r <= p[0] - x <= r and -r <= p[1] - y <= r and q != robot]

    def others_near(self, robot: str, x: float, y: float) -> list[Pose]:
        """The poses but ``robot``'s whose |dx| and |dy| from (x, y) are ≤ ``cell_m``,
        in order (looked up if (x, y) is ``robot``'s position, else scanned)."""
        k = self.index.get(robot)
        poses = self.poses
        if k is not None and poses[k][0] == x and poses[k][1] == y:
            return [poses[m] for m in self._partners[self._bounds[k]:self._bounds[k + 1]]]
        r = self.cell_m
        return [p for q, p in zip(self.ids, poses, strict=True)
                if -r <= p[0] - x <= r and -r <= p[1] - y <= r and q != robot]


def box_pairs(xy: np.ndarray, box_m: float, of: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """Every ordered pair (a, b), a ≠ b, of the points ``xy`` (N × ≥ 2) whose |dx| and |dy|
    are both ≤ ``box_m`` (m), sorted by a, then b: for each point, the others that
    :func:`others_near`'s scan finds round it, in their order (on a grid of cells a hair
    wider than ``box_m``, so that rounding never puts such a pair two cells apart).
    ``of``: only the pairs whose a is one of these points (indices; distinct), the
    same pairs as of all points, the others left out."""
    xy = xy[:, :2]
    if of is not None:  # the pairs of some points: each way, from those points
        me, other = _candidate_pairs(xy, box_m * CELL_MARGIN, both_ways=True, of=of)
        gap = xy[other] - xy[me]  # the scan's p - (x, y), the same IEEE subtractions
        keep = (me != other) & (np.abs(gap) <= box_m).all(axis=1)
        return _sorted_pairs(me[keep], other[keep], len(xy))
    a, b = _candidate_pairs(xy, box_m * CELL_MARGIN, both_ways=False)  # each pair once
    gap = xy[b] - xy[a]  # the scan's p - (x, y), the same IEEE subtractions (and a - b
    keep = (np.abs(gap) <= box_m).all(axis=1)  # is -(b - a) exactly: the box is symmetric)
    a, b = a[keep], b[keep]
    return _sorted_pairs(np.concatenate((a, b)), np.concatenate((b, a)), len(xy))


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
    """The poses but ``robot``'s whose |dx| and |dy| from (x, y) are ≤ ``radius_m``:
    every robot within ``radius_m`` (hypot(dx, dy) ≥ |dx|), **in the order given**, so
    a sum over them (eq. 20) is the same bit for bit as over all robots.

    A grid pays only when it is asked many times: the first query on a poses
    object scans them (a process that runs one controller asks once a tick:
    building a grid of 128 robots for one query cost 4× the scan), a second
    query on the same object builds the grid, and every later one shares it
    (the in-process run hands one poses object to every controller of the tick);
    the grid finds what the scan does. A :class:`~swarm.model.posetable.PoseTable`
    (a decoded clock) answers with the same box test over its flat floats: the same
    robots in the same order.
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


#: The poses object last asked for neighbours without a grid (see :func:`neighbours_within`).
_sensed: object = None


def neighbours_within(poses: Mapping[str, Pose], robot: str, x: float, y: float,
                      radius_m: float) -> dict[str, Pose]:
    """Every robot but ``robot`` whose centre is within ``radius_m`` of (x, y)
    (``math.hypot`` ≤ radius), id -> pose, **in the order given**: what a law's
    observation calls its neighbours. The box of :func:`others_near` first (a decoded
    clock's, or a grid shared by the controllers of a tick above
    :data:`GRID_FROM_ROBOTS` robots, asked again on one poses object), then the
    distance."""
    global _sensed
    hypot = math.hypot
    if type(poses) is PoseTable:
        found = poses.near_items(robot, x, y, radius_m)
    elif len(poses) > GRID_FROM_ROBOTS and _sensed is poses:
        ids = grid_of(poses, radius_m).ids_near(robot, x, y)
        found = [(r, poses[r]) for r in ids]
    else:
        _sensed = poses
        return {r: p for r, p in poses.items()
                if r != robot and hypot(p[0] - x, p[1] - y) <= radius_m}
    return {r: p for r, p in found if hypot(p[0] - x, p[1] - y) <= radius_m}


def all_others(poses: Mapping[str, Pose], robot: str) -> list[Pose]:
    """Every pose but ``robot``'s, in the order given."""
    return [p for r, p in poses.items() if r != robot]


def repellers(poses: Mapping[str, Pose], robot: str, x: float, y: float,
              radius_m: float) -> list[Pose]:
    """The poses that may repel ``robot`` at (x, y) (eq. 20, ``radius_m`` its ε0):
    every other robot within ``radius_m``, and perhaps some beyond, in the order
    given, by whichever look costs least: a decoded clock's box test (one pass over
    its flat floats, cheaper than handing every robot to the force's loop), else
    :func:`others_near` above :data:`GRID_FROM_ROBOTS` robots, else everyone. Robots
    beyond ε0 add no term to the force (poses are finite), so it is the same bit for
    bit whichever look it was."""
    if type(poses) is PoseTable:
        return poses.others_near(robot, x, y, radius_m)
    if len(poses) > GRID_FROM_ROBOTS:
        return others_near(poses, robot, x, y, radius_m)
    return all_others(poses, robot)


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
    xy = np.array(pts, dtype=float).reshape(-1, 2)
    if len(pts) > 1:
        a_idx, b_idx, dist = adjacent_pairs(xy, cell_m)
        best = closest_distance(xy, a_idx, b_idx, dist)
        contact = [(ids[i], ids[j])
                   for i, j in pairs_closer_than(xy, a_idx, b_idx, dist, limit_m)]
    if best > cell_m and len(ids) > 1:  # the closest pair may be farther apart: look
        # (a bound of the closest pair's distance: the closest pair seen, else any)
        seen = best if best < math.inf else \
            math.hypot(pts[1][0] - pts[0][0], pts[1][1] - pts[0][1])
        bound = min(below_m, seen)
        if bound > cell_m:  # a grid of cells of the bound misses no pair closer than it
            # (a swarm spread wider than cell_m, as a column of 128 is, comes here:
            # world each time its contact list is made, which in a Python loop was a
            # fifth of world's tick when it came every tick)
            best = min(bound, closest_distance(xy, *adjacent_pairs(xy, bound)))
    return contact, best


def closest_distance(xy: np.ndarray, a_idx: np.ndarray, b_idx: np.ndarray,
                     dist: np.ndarray) -> float:
    """The smallest ``math.hypot`` distance of the pairs (a, b) of the points ``xy``
    (N × 2; inf if no pair), given numpy's distance of each: numpy's hypot may differ
    from math.hypot in the last bit, so numpy picks the pairs near its minimum and
    math.hypot measures them (of numpy's differences, the same IEEE subtractions as
    Python's: a column of robots in their slots has hundreds of pairs tied there)."""
    if not len(dist):
        return math.inf
    near_min = dist <= dist.min() * HYPOT_ULPS
    a, b = a_idx[near_min], b_idx[near_min]
    return min(map(math.hypot, (xy[b, 0] - xy[a, 0]).tolist(),
                   (xy[b, 1] - xy[a, 1]).tolist()), default=math.inf)  # (NaN: none near)


def pairs_closer_than(xy: np.ndarray, a_idx: np.ndarray, b_idx: np.ndarray,
                      dist: np.ndarray, limit_m: float) -> list[tuple[int, int]]:
    """The pairs (a, b) of the points ``xy`` whose ``math.hypot`` distance is below
    ``limit_m``, in their order, given numpy's distance of each: numpy picks those
    near the limit, math.hypot measures them (as :func:`closest_distance` does)."""
    near = dist < limit_m * HYPOT_ULPS
    a, b = a_idx[near], b_idx[near]
    return [(i, j) for i, j, d in zip(
        a.tolist(), b.tolist(), map(math.hypot, (xy[b, 0] - xy[a, 0]).tolist(),
                                    (xy[b, 1] - xy[a, 1]).tolist()), strict=True)
            if d < limit_m]


#: The neighbour grid's cells are this much wider than the box asked for.
CELL_MARGIN = 1.0 + 1e-9
#: A relative margin wider than numpy's and math's hypot can differ by (≤ 1 ulp each).
HYPOT_ULPS = 1.0 + 1e-12


def adjacent_pairs(pts: Sequence[tuple[float, float]] | np.ndarray, cell_m: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every pair (a, b), a < b, of points (N × 2) in the same or adjacent cells of side
    ``cell_m`` (the pairs a loop over each point's 3 × 3 cells gives, and so every
    pair closer than ``cell_m``), sorted, with numpy's centre distance of each.

    Vectorised over the pairs: at 1,000 robots the loop over each one's 3 × 3 cells
    was the costliest step of world's tick.
    """
    xy = np.asarray(pts, dtype=float).reshape(-1, 2)
    p, q = _candidate_pairs(xy, cell_m, both_ways=False)
    a, b = _sorted_pairs(np.minimum(p, q), np.maximum(p, q), len(xy))
    dist = np.hypot(xy[b, 0] - xy[a, 0], xy[b, 1] - xy[a, 1])
    return a, b, dist


def _candidate_pairs(xy: np.ndarray, cell_m: float, both_ways: bool,
                     of: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (p, q) of the points ``xy`` (N × 2) in the same or adjacent cells of
    side ``cell_m`` (cell ``floor(x / cell_m)``, as that loop puts them): each
    unordered pair of distinct points once, or with ``both_ways`` each ordered pair
    and every (p, p), or (``of``, with ``both_ways``) those whose p is one of ``of``.
    In no particular order."""
    n = len(xy)
    if n == 0:
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    cx = np.floor(xy[:, 0] / cell_m).astype(np.int64)
    cy = np.floor(xy[:, 1] / cell_m).astype(np.int64)
    width = int(cy.max() - cy.min()) + 3  # a column of cells, and one either side
    key = (cx - cx.min()) * width + (cy - cy.min() + 1)
    order = key.argsort(kind="stable")  # (methods: numpy's functions wrap them)
    sorted_key = key[order]
    if of is not None:  # looked up by their keys, not their places in the order
        return _candidate_pairs_of(of, key[of], order, sorted_key, width)
    here = np.arange(n)
    # the cells (cx + dx, cy - 1 … cy + 1) are one run of keys: a range per column
    if both_ways:
        columns = [(dx, -1, 1) for dx in (-1, 0, 1)]
        starts, ends = [], []
    else:  # its own cell after it, the cell above, then the column after
        columns = [(0, 1, 1), (1, -1, 1)]
        starts, ends = [here + 1], [sorted_key.searchsorted(sorted_key, "right")]
    for dx, dy_lo, dy_hi in columns:
        base = sorted_key + dx * width
        starts.append(sorted_key.searchsorted(base + dy_lo, "left"))
        ends.append(sorted_key.searchsorted(base + dy_hi, "right"))
    lo, hi = np.concatenate(starts), np.concatenate(ends)
    counts = np.maximum(hi - lo, 0)
    total = int(counts.sum())
    first = np.tile(here, len(starts)).repeat(counts)
    offset = np.arange(total) - (counts.cumsum() - counts).repeat(counts)
    return order[first], order[lo.repeat(counts) + offset]


def _candidate_pairs_of(of: np.ndarray, of_key: np.ndarray, order: np.ndarray,
                        sorted_key: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_candidate_pairs` (``both_ways``) of the points ``of`` (keys ``of_key``)
    only: the same three runs of keys a point, searched in every point's keys."""
    starts, ends = [], []
    for dx in (-1, 0, 1):
        base = of_key + dx * width
        starts.append(sorted_key.searchsorted(base - 1, "left"))
        ends.append(sorted_key.searchsorted(base + 1, "right"))
    lo, hi = np.concatenate(starts), np.concatenate(ends)
    counts = np.maximum(hi - lo, 0)
    total = int(counts.sum())
    first = np.tile(of, 3).repeat(counts)
    offset = np.arange(total) - (counts.cumsum() - counts).repeat(counts)
    return first, order[lo.repeat(counts) + offset]


def _sorted_pairs(a: np.ndarray, b: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The pairs (a, b) of indices below ``n``, sorted by a, then b (one int sort)."""
    code = a * n + b
    code.sort()
    return code // n, code % n
