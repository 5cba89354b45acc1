"""Line-of-sight guidance for followers: go round walls, not into them.

Beyond the paper. A pure potential field traps a follower whose slot lies
behind a wall or inside a pocket (a property test found both: a stall behind a
2-cell wall, and a follower caught in a U of three cells; a third run squeezed
a follower between two cells that touch at a corner). When the straight
segment from the follower to its slot passes within ``clearance`` of an
obstacle cell, the follower is attracted instead to a subgoal: the farthest
point of an A* path (on the same 1 m grid, no corner cutting) from its cell to
the slot's cell that it can see. With a clear line to the slot, this is exactly
Algorithm 1.
"""

from __future__ import annotations

from swarm.model.grid import OccupancyGrid, PlanningError, astar_cells
from swarm.model.obstacles import ObstacleIndex

Point = tuple[float, float]


class LineOfSightGuide:
    """Chooses the point a follower is attracted to (its slot, or a subgoal)."""

    def __init__(self, grid: OccupancyGrid, obstacles: ObstacleIndex, clearance: float) -> None:
        self.grid = grid
        self.obstacles = obstacles
        self.clearance = clearance
        self._cache: dict[tuple[object, ...], list[Point]] = {}

    def _path(self, start: Point, goal: Point) -> list[Point] | None:
        grid = self.grid
        s, g = grid.cell_of(start), grid.cell_of(goal)
        if not (grid.is_free(s) and grid.is_free(g)):
            return None
        key = (s, g)
        if key not in self._cache:
            if len(self._cache) > 4096:
                self._cache.clear()
            try:
                self._cache[key] = [grid.centre_of(c) for c in astar_cells(grid, s, g)]
            except PlanningError:
                self._cache[key] = []
        return self._cache[key] or None

    def target(self, position: Point, slot: Point) -> Point:
        """The point (x m, y m) a follower at ``position`` is attracted to: ``slot`` when
        the line to it keeps ``clearance`` (m), else the farthest visible A* subgoal."""
        clear = self.obstacles.segment_clear
        if clear(position, slot, self.clearance):
            return slot
        path = self._path(position, slot)
        if path is None:
            return slot
        for point in reversed(path[1:]):
            if clear(position, point, self.clearance):
                return point
        return path[1] if len(path) > 1 else slot

