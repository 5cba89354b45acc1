"""Occupied 1 m cells, indexed by integer cell for constant-time neighbourhood look-ups.

Controllers ask many small questions per tick (which cells are within ε0, is
this segment clear); with a handful of cells numpy's per-call overhead costs
more than the arithmetic, and with thousands of cells a full scan does. The
index answers from the few cells around the query point, in plain Python, so
a query costs the same on a 3-cell map and on a 1000 × 1000 one.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # numpy is imported where it is used: the CLI imports this module
    import numpy as np  # before a node blocks its signals (numpy starts a thread)

NearPoint = tuple[float, float, float]  # (x, y) of the nearest point of a cell, distance
#: A cell measured in a scan of every cell costs about this many look-ups of a cell
#: round the point (timeit, 4-64 cells: ≈ 3 µs a scanned cell, ≈ 0.6 µs a look-up).
SCAN_COST = 5.0


class ObstacleIndex:
    """Occupied 1 m cells, given by their centres (x m, y m), keyed by integer cell."""

    def __init__(self, centres: Iterable[Sequence[float]]) -> None:
        self.centres = [(float(c[0]), float(c[1])) for c in centres]
        self.cells = {(math.floor(x), math.floor(y)) for x, y in self.centres}
        # the occupied cells' bounding box (cell indices): a point whose radius does
        # not reach it is near no cell, found without looking at the cells round it
        xs, ys = [i for i, _ in self.cells], [j for _, j in self.cells]
        self._box = (min(xs), max(xs), min(ys), max(ys)) if self.cells else (0, -1, 0, -1)
        self._corners: np.ndarray | None = None  # the cells as an array, for distances()

    def __len__(self) -> int:
        return len(self.cells)

    def near(self, x: float, y: float, radius: float) -> list[NearPoint]:
        """Nearest point and distance of every cell whose square is within ``radius``
        (none for a point with an infinite coordinate; poses are checked finite
        before they get here)."""
        out: list[NearPoint] = []
        i0, i1, j0, j1 = self._box
        # floor(x + r) < i0 is x + r < i0 for an integer i0, and so on: most robots of a
        # swarm are far from every cell, and are answered with four float comparisons
        if x + radius < i0 or x - radius >= i1 + 1 or y + radius < j0 or y - radius >= j1 + 1:
            return out
        lo_i, hi_i = max(math.floor(x - radius), i0), min(math.floor(x + radius), i1)
        lo_j, hi_j = max(math.floor(y - radius), j0), min(math.floor(y + radius), j1)
        if lo_i > hi_i or lo_j > hi_j:
            return out  # the cells round the point are all outside the box (or none)
        cells = self.cells
        for i in range(lo_i, hi_i + 1):
            px = min(max(x, i), i + 1.0)
            dx = x - px
            for j in range(lo_j, hi_j + 1):
                if (i, j) not in cells:
                    continue
                py = min(max(y, j), j + 1.0)
                d = math.hypot(dx, y - py)
                if d <= radius:
                    out.append((px, py, d))
        return out

    def maybe_near(self, x: np.ndarray, y: np.ndarray, radius: float) -> np.ndarray:
        """For each point (``x``, ``y``: arrays, m), whether :meth:`near` may find a cell
        (False: it finds none), by its first test, the occupied cells' bounding box."""
        import numpy as np

        i0, i1, j0, j1 = self._box
        if not self.cells:
            return np.zeros(len(x), dtype=bool)
        out: np.ndarray = ~((x + radius < i0) | (x - radius >= i1 + 1) |
                            (y + radius < j0) | (y - radius >= j1 + 1))
        return out

    def segments_surely_clear(self, ax: np.ndarray, ay: np.ndarray, bx: np.ndarray,
                              by: np.ndarray, clearance: float) -> np.ndarray:
        """For each segment a→b (arrays, m), True where :meth:`segment_clear` is True by its
        first test (the segment's box, grown by ``clearance``, misses the occupied cells'
        bounding box); False: it may or may not be clear."""
        import numpy as np

        if not self.cells:
            return np.ones(len(ax), dtype=bool)
        m = clearance
        bi0, bi1, bj0, bj1 = self._box
        forward_x, forward_y = ax <= bx, ay <= by
        lo_x, hi_x = np.where(forward_x, ax - m, bx - m), np.where(forward_x, bx + m, ax + m)
        lo_y, hi_y = np.where(forward_y, ay - m, by - m), np.where(forward_y, by + m, ay + m)
        out: np.ndarray = ((hi_x < bi0) | (lo_x >= bi1 + 2) | (hi_y < bj0) |
                           (lo_y >= bj1 + 2))
        return out

    def distance(self, x: float, y: float, horizon: float = 3.0) -> float:
        """Distance from (x, y) to the nearest cell (inf when there is none)."""
        near = self.near(x, y, horizon)
        if near:
            return min(d for _, _, d in near)
        return self._scan(x, y)

    def distance_below(self, x: float, y: float, limit: float) -> float:
        """The distance from (x, y) to the nearest cell if it is below ``limit`` (m),
        else some distance ≥ ``limit`` (inf), by whichever of the cells round the
        point and every cell is fewer to look at; equal to :meth:`distance` there."""
        if (2.0 * limit + 2.0) ** 2 > SCAN_COST * len(self.cells):
            return self._scan(x, y)
        near = self.near(x, y, limit)
        return min(d for _, _, d in near) if near else math.inf

    def distances(self, xy: np.ndarray) -> np.ndarray:
        """For each point of ``xy`` (N × 2, m), the distance to the nearest cell, as
        :meth:`_scan` measures it but with numpy's hypot (which may differ from
        ``math.hypot`` in the last bit); N × cells floats at once, for few cells."""
        import numpy as np

        if not self.cells:
            return np.full(len(xy), math.inf)
        if self._corners is None:  # the cells do not change: one array, made once
            self._corners = np.array(sorted(self.cells), dtype=float)  # lower-left (i, j)
        corner = self._corners
        x, y = xy[:, :1], xy[:, 1:2]
        px = np.minimum(np.maximum(x, corner[:, 0]), corner[:, 0] + 1.0)
        py = np.minimum(np.maximum(y, corner[:, 1]), corner[:, 1] + 1.0)
        nearest: np.ndarray = np.hypot(x - px, y - py).min(axis=1)
        return nearest

    def _scan(self, x: float, y: float) -> float:
        """Distance to the nearest of every cell (each measured as :meth:`near` does)."""
        best = math.inf
        for i, j in self.cells:
            px = min(max(x, i), i + 1.0)
            py = min(max(y, j), j + 1.0)
            best = min(best, math.hypot(x - px, y - py))
        return best

    def segment_clear(self, a: Sequence[float], b: Sequence[float], clearance: float) -> bool:
        """True when segment a→b keeps at least ``clearance`` from every cell.

        Slab test against each nearby cell square grown by ``clearance`` (a
        square margin: slightly conservative at the corners).
        """
        if not self.cells:
            return True
        ax, ay, bx, by = a[0], a[1], b[0], b[1]
        dx, dy = bx - ax, by - ay
        m = clearance
        # the cells [i0, i1) × [j0, j1) round the segment, cut to the occupied ones' box
        bi0, bi1, bj0, bj1 = self._box
        lo_x, hi_x = (ax - m, bx + m) if ax <= bx else (bx - m, ax + m)
        lo_y, hi_y = (ay - m, by + m) if ay <= by else (by - m, ay + m)
        if hi_x < bi0 or lo_x >= bi1 + 2 or hi_y < bj0 or lo_y >= bj1 + 2:
            return True  # the box is empty: i1 <= bi0 or i0 > bi1 (or j likewise)
        i0, i1 = max(math.floor(lo_x) - 1, bi0), min(math.floor(hi_x) + 1, bi1 + 1)
        j0, j1 = max(math.floor(lo_y) - 1, bj0), min(math.floor(hi_y) + 1, bj1 + 1)
        if i0 >= i1 or j0 >= j1:
            return True  # no occupied cell round it
        if (i1 - i0) * (j1 - j0) > len(self.cells):  # fewer cells than the box holds
            candidates = [(i, j) for i, j in self.cells if i0 <= i < i1 and j0 <= j < j1]
        else:
            candidates = [(i, j) for i in range(i0, i1) for j in range(j0, j1)
                          if (i, j) in self.cells]
        return not any(_segment_hits_box(ax, ay, dx, dy, i - m, j - m, i + 1.0 + m, j + 1.0 + m)
                       for i, j in candidates)


def _segment_hits_box(ax: float, ay: float, dx: float, dy: float,
                      x0: float, y0: float, x1: float, y1: float) -> bool:
    t0, t1 = 0.0, 1.0
    for start, delta, lo, hi in ((ax, dx, x0, x1), (ay, dy, y0, y1)):
        if abs(delta) < 1e-12:
            if start < lo or start > hi:
                return False
            continue
        ta, tb = (lo - start) / delta, (hi - start) / delta
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            return False
    return True
