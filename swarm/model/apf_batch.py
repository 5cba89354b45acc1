"""Algorithm 1 for many followers at once: :func:`swarm.model.apf.apf_command` by rows.

Row k of the arrays is one follower; what it gets is what the per-robot code gets
(:class:`swarm.model.laws.apf.ApfLaw`): its pose, its slot, its reference's heading,
the robots that may repel it (in the clock's order), its swirl sign. Each step is
the per-robot code's, the same IEEE operations in the same order, over arrays
(:mod:`swarm.model.vecmath`: numpy for what is exactly rounded, ``math`` per
element for the rest), so a row's command is the per-robot command bit for bit,
whatever else is in the batch (a property test holds it, with faults and noise).

Where the per-robot code branches on something rare, the batch finds the rows
that may take the branch with exact comparisons and runs the per-robot code on
them alone: line-of-sight guidance (a robot whose segment to its slot comes near
the occupied cells' bounding box) and the obstacle cells within ε0 (eqs. 19–20,
with the swirl sign's choice). The robot–robot repulsion (eq. 20) is a sum over
neighbours in the clock's order, added from 0.0 term by term as the scalar loop
adds them: its terms are computed for every pair at once, then added rank by
rank (the first neighbour of every row, then the second, ...).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import compress, repeat
from operator import is_not

import numpy as np

from swarm.model import vecmath as vm
from swarm.model.apf import ApfParams, _repulsion, choose_swirl_sign
from swarm.model.guidance import LineOfSightGuide
from swarm.model.obstacles import NearPoint, ObstacleIndex

#: Below this centre distance (m) another robot adds no term (as in the scalar code).
_TOUCHING_M = 1e-9


def ordered_sums(rows: np.ndarray, terms: np.ndarray, n: int) -> np.ndarray:
    """Per row r < ``n``, 0.0 + the ``terms`` of ``rows == r`` added one by one in the
    order given (``rows`` grouped: each row's terms together), as a loop adds them.

    Rank by rank: the first term of every row, then the second. A row without a term
    at some rank adds nothing, which is what adding 0.0 would do: such a sum is never
    −0.0 (x + y is −0.0 only when both are), and s + 0.0 = s for any other s."""
    out = np.zeros(n)
    if not len(rows):
        return out
    starts = np.flatnonzero(np.concatenate(([True], rows[1:] != rows[:-1])))
    rank = np.arange(len(rows)) - np.repeat(starts, np.diff(np.append(starts, len(rows))))
    for r in range(int(rank.max()) + 1):
        at = rank == r
        out[rows[at]] += terms[at]  # one term per row at each rank: no index repeats
    return out


def robot_repulsion(x: np.ndarray, y: np.ndarray, rows: np.ndarray, ox: np.ndarray,
                    oy: np.ndarray, eps0: float, k_rep: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`swarm.model.apf._robot_repulsion` of every row: the other robots at
    (``ox``, ``oy``) of row ``rows`` (grouped by row, each row's in the clock's order)
    repel the robot at (``x[row]``, ``y[row]``)."""
    dx, dy = ox - x[rows], oy - y[rows]
    eps = vm.hypot(dx, dy)
    keep = (eps > _TOUCHING_M) & (eps <= eps0)  # the loop's `continue`, negated
    rows, dx, dy, eps = rows[keep], dx[keep], dy[keep], eps[keep]
    scale = k_rep / vm.cube(eps) * (1.0 / eps0 - 1.0 / eps)  # ≤ 0 inside ε0
    n = len(x)
    return ordered_sums(rows, scale * dx, n), ordered_sums(rows, scale * dy, n)


def guided_slots(x: np.ndarray, y: np.ndarray, sx: np.ndarray, sy: np.ndarray,
                 dist: np.ndarray, p: ApfParams, guides: Sequence[LineOfSightGuide | None]
                 ) -> np.ndarray:
    """Line-of-sight guidance of the rows farther than δ from their slot (``dist``):
    each row's target replaces (``sx``, ``sy``) in place; the rows whose target moved."""
    guide = guides[0] if len(guides) else None  # (one parameter set: all have one, or none)
    if guide is None:
        return np.zeros(len(x), dtype=bool)
    look = (dist > p.stop_tolerance) & ~guide.obstacles.segments_surely_clear(
        x, y, sx, sy, guide.clearance)
    moved = np.zeros(len(x), dtype=bool)
    for k in np.flatnonzero(look).tolist():
        g = guides[k]
        if g is None:
            continue
        slot = (float(sx[k]), float(sy[k]))
        target = g.target((float(x[k]), float(y[k])), slot)
        if target != slot:
            sx[k], sy[k] = target
            moved[k] = True
    return moved


def obstacles_near(x: np.ndarray, y: np.ndarray, obstacles: ObstacleIndex, radius: float
                   ) -> dict[int, list[NearPoint]]:
    """Row -> the cells within ``radius`` (``obstacles.near``), for the rows that have any."""
    out: dict[int, list[NearPoint]] = {}
    for k in np.flatnonzero(obstacles.maybe_near(x, y, radius)).tolist():
        near = obstacles.near(float(x[k]), float(y[k]), radius)
        if near:
            out[k] = near
    return out


def apf_commands(me: np.ndarray, slot: np.ndarray, reference_heading: np.ndarray,
                 pair_rows: np.ndarray, pair_xy: np.ndarray, p: ApfParams,
                 obstacles: ObstacleIndex, guides: Sequence[LineOfSightGuide | None],
                 swirl: list[float | None]) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Algorithm 1's (v, ω) of every row (see the module docstring), and the rows whose
    swirl sign changed.

    ``me`` (n × 3), ``slot`` (n × 2: where the slot is, before guidance),
    ``reference_heading`` (n); ``pair_rows``/``pair_xy`` (m, m × ≥ 2): the robots that
    may repel each row (those within ε0 and perhaps more), grouped by row, each row's in
    the clock's order; ``guides``: each row's guide (None: none; rows of one parameter
    set: all have one or none has); ``swirl``: each
    row's swirl sign, updated in place as the per-robot law updates its own. A guide
    per row, since each law has its own (the first row's finds which rows may need a
    look: every row's guide is of the run's map)."""
    n = len(me)
    x, y, th = me[:, 0], me[:, 1], me[:, 2]
    sx, sy = slot[:, 0].copy(), slot[:, 1].copy()
    dist = vm.hypot(sx - x, sy - y)
    moved = guided_slots(x, y, sx, sy, dist, p, guides)
    if moved.any():
        dist[moved] = vm.hypot(sx[moved] - x[moved], sy[moved] - y[moved])
    near = obstacles_near(x, y, obstacles, p.eps0_obstacle)
    changed = _update_swirl(swirl, near, x, y, sx, sy, obstacles, p)
    v, w = np.zeros(n), np.zeros(n)
    stop = dist <= p.stop_tolerance
    go = np.flatnonzero(~stop)
    if len(go):
        v[go], w[go] = _drive(go, x, y, th, sx, sy, near, swirl, pair_rows, pair_xy, p)
    if p.align_heading and stop.any():
        err = vm.wrap_angle(reference_heading[stop] - th[stop])
        w[stop] = np.where(np.abs(err) > p.align_tolerance_rad,
                           vm.saturate(p.heading_gain * err, p.omega_max), 0.0)
    return v, w, changed


def _update_swirl(swirl: list[float | None], near: dict[int, list[NearPoint]],
                  x: np.ndarray, y: np.ndarray, sx: np.ndarray, sy: np.ndarray,
                  obstacles: ObstacleIndex, p: ApfParams) -> list[int]:
    """The per-robot law's swirl rule: chosen on entering a cell's ε0, kept while any
    cell is within it, forgotten once none is; the rows whose sign changed."""
    signed = compress(range(len(swirl)), map(is_not, swirl, repeat(None)))
    changed = [k for k in signed if k not in near]
    for k in changed:
        swirl[k] = None
    for k, cells in near.items():
        if swirl[k] is None:  # (the sign's choice reads the position, not the heading)
            swirl[k] = choose_swirl_sign((float(x[k]), float(y[k]), 0.0),
                                         (float(sx[k]), float(sy[k])), obstacles, p, cells)
            changed.append(k)
    return changed


def _drive(go: np.ndarray, x: np.ndarray, y: np.ndarray, th: np.ndarray, sx: np.ndarray,
           sy: np.ndarray, near: dict[int, list[NearPoint]], swirl: list[float | None],
           pair_rows: np.ndarray, pair_xy: np.ndarray, p: ApfParams
           ) -> tuple[np.ndarray, np.ndarray]:
    """(v, ω) of the rows ``go``, those not within δ of their slot (Algorithm 1 lines 2–12)."""
    x, y, th, sx, sy = x[go], y[go], th[go], sx[go], sy[go]
    index = np.full(len(swirl), -1)  # row -> its place among the rows that go
    index[go] = np.arange(len(go))
    fx = p.k_att * (sx - x)  # eq. 18
    fy = p.k_att * (sy - y)
    for k, cells in near.items():  # eq. 20 of the cells, with the swirl (few rows)
        j = int(index[k])
        if j >= 0:
            rx, ry = _repulsion(float(x[j]), float(y[j]), cells, p.eps0_obstacle, p.k_rep,
                                p.swirl * (swirl[k] or 1.0))
            fx[j], fy[j] = fx[j] + rx, fy[j] + ry
    keep = index[pair_rows] >= 0
    rows = index[pair_rows[keep]]
    robots_x, robots_y = robot_repulsion(x, y, rows, pair_xy[keep, 0], pair_xy[keep, 1],
                                         p.eps0_robot, p.k_rep)
    fx, fy = fx + robots_x, fy + robots_y  # eq. 21
    heading_error = vm.wrap_angle(vm.atan2(fy, fx) - th)
    v = vm.hypot(fx, fy)
    v = np.where(p.v_max < v, p.v_max, v)  # min(‖F‖, v_max)
    if p.speed_alignment == "cosine":
        c = vm.cos(heading_error)
        v = v * np.where(c > 0.0, c, 0.0)  # max(0, cos e_θ)
    return v, vm.saturate(p.heading_gain * heading_error, p.omega_max)
