import heapq
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.model.grid import (
    OccupancyGrid,
    PlanningError,
    astar_cells,
    corner_points,
    path_length,
    plan_path,
)


def dijkstra_length(grid: OccupancyGrid, start, goal, connectivity=8):
    """Reference: uniform-cost search with the same move rules, no heuristic."""
    steps = [(1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0)]
    if connectivity == 8:
        steps += [(1, 1, math.sqrt(2)), (1, -1, math.sqrt(2)), (-1, 1, math.sqrt(2)),
                  (-1, -1, math.sqrt(2))]
    dist = {start: 0.0}
    heap = [(0.0, start)]
    while heap:
        d, (i, j) = heapq.heappop(heap)
        if (i, j) == goal:
            return d
        if d > dist[(i, j)]:
            continue
        for di, dj, c in steps:
            n = (i + di, j + dj)
            if not grid.is_free(n):
                continue
            if di and dj and not (grid.is_free((i + di, j)) and grid.is_free((i, j + dj))):
                continue
            if d + c < dist.get(n, math.inf):
                dist[n] = d + c
                heapq.heappush(heap, (d + c, n))
    return None


@st.composite
def random_grids(draw):
    w = draw(st.integers(3, 12))
    h = draw(st.integers(3, 12))
    cells = draw(st.sets(st.tuples(st.integers(0, w - 1), st.integers(0, h - 1)),
                         max_size=w * h // 2))
    obstacles = [[i + 0.5, j + 0.5] for i, j in cells]
    grid = OccupancyGrid.from_bounds([0, 0, w, h], obstacles)
    free = [(i, j) for i in range(w) for j in range(h) if (i, j) not in cells]
    if len(free) < 2:
        free = [(0, 0), (w - 1, h - 1)]
    start = draw(st.sampled_from(free))
    goal = draw(st.sampled_from(free))
    return grid, start, goal


def cell_steps_valid(grid, cells):
    for (i, j), (k, m) in itertools.pairwise(cells):
        di, dj = k - i, m - j
        assert max(abs(di), abs(dj)) == 1
        assert grid.is_free((k, m))
        if di and dj:
            assert grid.is_free((i + di, j)) and grid.is_free((i, j + dj)), "corner cut"


@settings(max_examples=200, deadline=None)
@given(random_grids(), st.sampled_from([4, 8]))
def test_astar_is_optimal_and_legal_or_reports_unreachable(case, connectivity):
    grid, start, goal = case
    if grid.blocked[start] or grid.blocked[goal]:
        with pytest.raises(PlanningError, match="inside an obstacle"):
            astar_cells(grid, start, goal, connectivity)
        return
    ref = dijkstra_length(grid, start, goal, connectivity)
    if ref is None:
        with pytest.raises(PlanningError, match="unreachable"):
            astar_cells(grid, start, goal, connectivity)
        return
    cells = astar_cells(grid, start, goal, connectivity)
    assert cells[0] == start and cells[-1] == goal
    cell_steps_valid(grid, cells)
    length = sum(math.dist(a, b) for a, b in itertools.pairwise(cells))
    assert math.isclose(length, ref, abs_tol=1e-9)


def test_no_diagonal_past_an_occupied_corner():
    grid = OccupancyGrid.from_bounds([0, 0, 3, 3], [[1.5, 0.5]])
    cells = astar_cells(grid, (0, 0), (2, 1))
    cell_steps_valid(grid, cells)
    assert (1, 0) not in cells


def test_start_goal_errors_are_clear():
    grid = OccupancyGrid.from_bounds([0, 0, 5, 5], [[2.5, 2.5]])
    with pytest.raises(PlanningError, match=r"start \(2.5, 2.5\) is inside an obstacle"):
        plan_path(grid, (2.5, 2.5), (4.5, 4.5))
    with pytest.raises(PlanningError, match="outside the map"):
        plan_path(grid, (0.5, 0.5), (9.5, 4.5))
    walled = OccupancyGrid.from_bounds([0, 0, 5, 5], [[2.5, y + 0.5] for y in range(5)])
    with pytest.raises(PlanningError, match="unreachable"):
        plan_path(walled, (0.5, 0.5), (4.5, 4.5))


def test_inflation_blocks_cells_near_obstacles_for_wide_robots():
    narrow = OccupancyGrid.from_bounds([0, 0, 5, 5], [[2.5, 2.5]], inflation=0.3)
    wide = OccupancyGrid.from_bounds([0, 0, 5, 5], [[2.5, 2.5]], inflation=0.55)
    wider = OccupancyGrid.from_bounds([0, 0, 5, 5], [[2.5, 2.5]], inflation=0.75)
    assert narrow.blocked.sum() == 1
    assert wide.blocked.sum() == 5  # orthogonal neighbours' centres are 0.5 m away
    assert wider.blocked.sum() == 9  # diagonal ones 0.707 m


def test_plan_path_ends_exactly_and_keeps_corners_only():
    grid = OccupancyGrid.from_bounds([0, 0, 12, 12], [[5.5, 5.5], [5.5, 6.5]])
    pts = plan_path(grid, (1.5, 5.5), (10.5, 6.5))
    assert pts[0] == (1.5, 5.5) and pts[-1] == (10.5, 6.5)
    for a, b, c in zip(pts, pts[1:], pts[2:], strict=False):
        cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
        assert abs(cross) > 1e-9, "collinear waypoint kept"
    obstacles = np.array([[5.5, 5.5], [5.5, 6.5]])
    for a, b in itertools.pairwise(pts):
        for t in np.linspace(0, 1, 50):
            p = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
            d = np.hypot(np.maximum(abs(p[0] - obstacles[:, 0]) - 0.5, 0),
                         np.maximum(abs(p[1] - obstacles[:, 1]) - 0.5, 0))
            assert d.min() >= 0.5 - 1e-9
    assert path_length(pts) >= math.dist((1.5, 5.5), (10.5, 6.5))


def test_off_centre_start_and_goal_join_the_cell_centre_lines():
    grid = OccupancyGrid.from_bounds([0, 0, 12, 12], [[5.5, 6.5]])
    pts = plan_path(grid, (0.0, 5.875), (10.0, 5.875))
    assert pts[0] == (0.0, 5.875) and pts[-1] == (10.0, 5.875)
    # each joins the line at its nearest point (the start behind the first centre:
    # that centre; the goal beside the line: its foot, not its cell's centre)
    assert (0.5, 5.5) in pts and (10.0, 5.5) in pts and (10.5, 5.5) not in pts
    assert all(p[1] == 5.5 for p in pts[1:-1])


def test_an_off_centre_start_does_not_hop_back_to_its_cell_centre():
    grid = OccupancyGrid.from_bounds([0, 0, 12, 12], [[5.5, 5.5]])
    pts = plan_path(grid, (1.9375, 4.5), (10.0, 5.0))
    assert pts[0] == (1.9375, 4.5) and (1.5, 4.5) not in pts


def test_corner_points_of_straight_run():
    assert corner_points([(0, 0), (1, 0), (2, 0), (3, 1)]) == [(0, 0), (2, 0), (3, 1)]
