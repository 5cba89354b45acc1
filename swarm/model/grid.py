"""Occupancy grid on the paper's 1 m lattice and A* search on it (eq. 16).

Cells are 1 m squares centred on half-integers: the obstacle ``[5.5, 6.5]``
occupies x ∈ [5, 6], y ∈ [6, 7]. The search is 8-connected; a diagonal step is
allowed only when both cells it squeezes between are free, so no step cuts the
corner of an occupied cell (a 4-connected search is available for comparison,
its paths are up to √2 longer). With that rule every segment of the path keeps
at least 0.5 m from every obstacle cell, so for robots narrower than that the
inflation by the robot radius blocks no extra cell; wider robots block every
cell whose centre is closer than the radius to an obstacle.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from swarm.model.obstacles import ObstacleIndex

Point = tuple[float, float]
Cell = tuple[int, int]

_SQRT2 = math.sqrt(2.0)
#: What every segment between cell centres keeps from obstacle cells (m), the
#: diagonal steps included, since no step may cut an occupied corner.
GRID_CLEARANCE = 0.5


class PlanningError(ValueError):
    """The planner cannot produce a path (start/goal blocked, goal unreachable)."""


def point_to_cells_distance(x: float, y: float, centres: np.ndarray) -> np.ndarray:
    """Distance from (x, y) to each 1 m cell square given by its centre (N×2)."""
    if len(centres) == 0:
        return np.empty(0)
    dx = np.maximum(np.abs(x - centres[:, 0]) - 0.5, 0.0)
    dy = np.maximum(np.abs(y - centres[:, 1]) - 0.5, 0.0)
    distance: np.ndarray = np.hypot(dx, dy)
    return distance


@dataclass(frozen=True)
class OccupancyGrid:
    """A rectangular window of the 1 m lattice with occupied cells.

    ``origin`` is the integer corner (xmin, ymin); cell (i, j) has its centre at
    (xmin + i + 0.5, ymin + j + 0.5). ``blocked`` holds the occupied cells and,
    when ``inflation`` > 0, every cell whose centre lies closer than
    ``inflation`` to an occupied cell.
    """

    origin: tuple[int, int]
    width: int
    height: int
    obstacles: np.ndarray  # N×2 cell centres, as given
    inflation: float = 0.0
    blocked: np.ndarray = field(init=False, repr=False)  # width×height bool

    def __post_init__(self) -> None:
        blocked = np.zeros((self.width, self.height), dtype=bool)
        reach = math.ceil(self.inflation)
        for ox, oy in self.obstacles:
            ci, cj = self.cell_of((float(ox), float(oy)))
            for i in range(ci - reach, ci + reach + 1):
                for j in range(cj - reach, cj + reach + 1):
                    if not (0 <= i < self.width and 0 <= j < self.height):
                        continue
                    if (i, j) == (ci, cj):
                        blocked[i, j] = True
                        continue
                    cx, cy = self.centre_of((i, j))
                    dist = point_to_cells_distance(cx, cy, np.array([[ox, oy]]))[0]
                    if dist < self.inflation:
                        blocked[i, j] = True
        object.__setattr__(self, "blocked", blocked)

    @classmethod
    def from_bounds(
        cls,
        bounds: Sequence[float],
        obstacles: Iterable[Sequence[float]],
        inflation: float = 0.0,
    ) -> OccupancyGrid:
        """Build the grid covering ``bounds`` = [xmin, ymin, xmax, ymax] (m)."""
        xmin, ymin = math.floor(bounds[0]), math.floor(bounds[1])
        xmax, ymax = math.ceil(bounds[2]), math.ceil(bounds[3])
        obs = np.array([list(o) for o in obstacles], dtype=float).reshape(-1, 2)
        return cls((xmin, ymin), xmax - xmin, ymax - ymin, obs, inflation)

    def cell_of(self, point: Sequence[float]) -> Cell:
        """The cell (i, j) that contains ``point`` (x m, y m); it may lie outside the grid."""
        return (
            math.floor(point[0]) - self.origin[0],
            math.floor(point[1]) - self.origin[1],
        )

    def centre_of(self, cell: Cell) -> Point:
        """The centre (x m, y m) of cell (i, j)."""
        return (self.origin[0] + cell[0] + 0.5, self.origin[1] + cell[1] + 0.5)

    def inside(self, cell: Cell) -> bool:
        """Whether cell (i, j) lies in the grid."""
        return 0 <= cell[0] < self.width and 0 <= cell[1] < self.height

    def is_free(self, cell: Cell) -> bool:
        """Whether cell (i, j) lies in the grid and is not blocked (occupied or inflated)."""
        return self.inside(cell) and not self.blocked[cell]


def _check_ends(grid: OccupancyGrid, start: Cell, goal: Cell) -> None:
    """:class:`PlanningError` if start or goal is outside the grid or blocked."""
    for name, cell in (("start", start), ("goal", goal)):
        if not grid.inside(cell):
            raise PlanningError(f"{name} {grid.centre_of(cell)} is outside the map")
        if grid.blocked[cell]:
            raise PlanningError(f"{name} {grid.centre_of(cell)} is inside an obstacle")


def _moves(connectivity: int, goal: Cell
           ) -> tuple[Callable[[int, int], float], list[tuple[int, int, float]]]:
    """A*'s heuristic towards ``goal`` and its steps (di, dj, length) for the
    connectivity: octile distance and 8 steps, or Manhattan distance and 4."""
    gi, gj = goal
    if connectivity == 8:
        def octile(i: int, j: int) -> float:
            dx, dy = abs(i - gi), abs(j - gj)
            return (dx + dy) + (_SQRT2 - 2.0) * min(dx, dy)
        return octile, [(1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0),
                        (1, 1, _SQRT2), (1, -1, _SQRT2), (-1, 1, _SQRT2), (-1, -1, _SQRT2)]

    def manhattan(i: int, j: int) -> float:
        return float(abs(i - gi) + abs(j - gj))
    return manhattan, [(1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0)]


def _walk_back(parent: dict[int, int], goal_idx: int, height: int) -> list[Cell]:
    """The cells from the start to the goal, by the parents A* recorded."""
    path: list[Cell] = []
    idx = goal_idx
    while idx != -1:
        path.append(divmod(idx, height))
        idx = parent[idx]
    path.reverse()
    return path


def astar_cells(grid: OccupancyGrid, start: Cell, goal: Cell, connectivity: int = 8) -> list[Cell]:
    """A* over grid cells: F(x) = g(x) + h(x) (eq. 16), heapq open set.

    g is the travelled length (1 per straight step, √2 per diagonal), h the
    octile distance (8-connected) or Manhattan distance (4-connected); both are
    consistent, so the first time the goal is popped its path is optimal.
    Ties on F are broken towards smaller h, then by insertion order, so the
    result is deterministic. Raises :class:`PlanningError` when start or goal is
    outside the grid or blocked, or when the goal is unreachable.
    """
    if connectivity not in (4, 8):
        raise ValueError(f"connectivity must be 4 or 8, got {connectivity}")
    _check_ends(grid, start, goal)
    width, height = grid.width, grid.height
    blocked = grid.blocked.ravel().tolist()  # index = i * height + j
    heuristic, steps = _moves(connectivity, goal)

    start_idx = start[0] * height + start[1]
    goal_idx = goal[0] * height + goal[1]
    g_cost = {start_idx: 0.0}
    parent: dict[int, int] = {start_idx: -1}
    closed = bytearray(width * height)
    counter = 0
    h0 = heuristic(*start)
    open_heap: list[tuple[float, float, int, int]] = [(h0, h0, 0, start_idx)]

    while open_heap:
        _, _, _, idx = heapq.heappop(open_heap)
        if closed[idx]:
            continue
        if idx == goal_idx:
            return _walk_back(parent, goal_idx, height)
        closed[idx] = 1
        i, j = divmod(idx, height)
        g_here = g_cost[idx]
        for di, dj, cost in steps:
            ni, nj = i + di, j + dj
            if not (0 <= ni < width and 0 <= nj < height):
                continue
            nidx = ni * height + nj
            if blocked[nidx] or closed[nidx]:
                continue
            if di and dj and (blocked[ni * height + j] or blocked[i * height + nj]):
                continue  # would cut the corner of an occupied cell
            g_new = g_here + cost
            if g_new < g_cost.get(nidx, math.inf):
                g_cost[nidx] = g_new
                parent[nidx] = idx
                h = heuristic(ni, nj)
                counter += 1
                heapq.heappush(open_heap, (g_new + h, h, counter, nidx))
    raise PlanningError(
        f"goal {grid.centre_of(goal)} is unreachable from {grid.centre_of(start)}")


def corner_points(cells: Sequence[Cell]) -> list[Cell]:
    """Keep the first and last cell and every cell where the direction changes."""
    if len(cells) <= 2:
        return list(cells)
    out = [cells[0]]
    for prev, here, nxt in zip(cells, cells[1:], cells[2:], strict=False):
        if (here[0] - prev[0], here[1] - prev[1]) != (nxt[0] - here[0], nxt[1] - here[1]):
            out.append(here)
    out.append(cells[-1])
    return out


def drop_collinear(points: Sequence[Point], tol: float = 1e-9) -> list[Point]:
    """Remove every point that lies on the segment between its neighbours."""
    out: list[Point] = []
    for p in points:
        if out and math.dist(out[-1], p) < tol:
            continue
        while len(out) >= 2:
            a, b = out[-2], out[-1]
            cross = (b[0] - a[0]) * (p[1] - b[1]) - (b[1] - a[1]) * (p[0] - b[0])
            forward = (b[0] - a[0]) * (p[0] - b[0]) + (b[1] - a[1]) * (p[1] - b[1]) >= 0
            if abs(cross) < tol and forward:
                out.pop()
            else:
                break
        out.append(p)
    return out


def plan_path(
    grid: OccupancyGrid, start: Point, goal: Point, connectivity: int = 8
) -> list[Point]:
    """The leader's waypoints: A* corners from ``start`` to ``goal``.

    The path runs from the exact start point through the centres of the cells
    where the A* path turns to the exact goal point (start and goal need not be
    cell centres). The centres of the start and goal cells are waypoints too,
    unless going straight past them keeps the 0.5 m clearance that the grid's
    cell-centre lines have: a property test found a straight run off those
    lines grazing a cell, and another a leader that drove back to its own cell
    centre into its follower. Collinear points are dropped.
    """
    cells = astar_cells(grid, grid.cell_of(start), grid.cell_of(goal), connectivity)
    points = [(float(start[0]), float(start[1]))]
    points += [grid.centre_of(c) for c in corner_points(cells)]
    points.append((float(goal[0]), float(goal[1])))
    index = ObstacleIndex(grid.obstacles)
    clearance = max(GRID_CLEARANCE, grid.inflation)
    if len(points) > 2:
        if index.segment_clear(points[0], points[2], clearance):
            points.pop(1)
        else:
            points[1] = _foot(points[0], points[1], points[2], index, grid.inflation)
    if len(points) > 2:
        if index.segment_clear(points[-3], points[-1], clearance):
            points.pop(-2)
        else:
            points[-2] = _foot(points[-1], points[-2], points[-3], index, grid.inflation)
    return drop_collinear(points)


def _foot(p: Point, centre: Point, toward: Point, index: ObstacleIndex,
          clearance: float) -> Point:
    """Where an off-centre start (or goal) ``p`` joins the cell-centre line
    ``centre``→``toward``: the nearest point of that segment, if the hop there
    keeps ``clearance`` (m), else the cell ``centre`` itself. Hopping back to the
    centre of its own cell made a leader turn round towards its own followers
    (a property test found the collision)."""
    (cx, cy), (tx, ty) = centre, toward
    dx, dy = tx - cx, ty - cy
    length2 = dx * dx + dy * dy
    if length2 == 0.0:
        return centre
    u = min(1.0, max(0.0, ((p[0] - cx) * dx + (p[1] - cy) * dy) / length2))
    foot = (cx + u * dx, cy + u * dy)
    return foot if index.segment_clear(p, foot, clearance) else centre


def path_length(points: Sequence[Point]) -> float:
    """Length of the polyline through ``points`` (m); 0 for fewer than two."""
    return sum(math.dist(a, b) for a, b in itertools.pairwise(points))
