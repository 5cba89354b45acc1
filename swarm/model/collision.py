"""Collision checks: robot–robot (discs) and robot–obstacle (disc vs 1 m cell)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from swarm.model.neighbours import GRID_FROM_ROBOTS, HYPOT_ULPS, pairs_within
from swarm.model.obstacles import ObstacleIndex

#: Cell of the contact check's neighbour grid (m): pairs closer than this are found
#: by the grid, the rare run whose robots are all farther apart by a plain loop.
CONTACT_CELL_M = 1.0
#: Up to this many occupied cells, :func:`obstacle_gaps` measures every robot against
#: every cell at once with numpy to find the few it must measure exactly (8 MB of
#: floats at 1,000 robots); on a bigger map, each robot round its own position.
VECTOR_CELLS_MAX = 128


def robot_contacts(poses: Mapping[str, Sequence[float]], radius: float,
                   below_m: float = math.inf) -> tuple[list[tuple[str, str]], float]:
    """Pairs whose discs overlap (centre distance < 2r), and the smallest centre
    distance (m) if it is below ``below_m`` (else some distance ≥ ``below_m``), by a
    neighbour grid (:func:`~swarm.model.neighbours.pairs_within`)."""
    if len(poses) <= GRID_FROM_ROBOTS:
        return robot_contacts_all_pairs(poses, radius)
    return pairs_within(poses, 2.0 * radius, max(2.0 * radius, CONTACT_CELL_M), below_m)


def robot_contacts_all_pairs(poses: Mapping[str, Sequence[float]], radius: float,
                             below_m: float = math.inf) -> tuple[list[tuple[str, str]], float]:
    """:func:`robot_contacts` by looking at every pair (the reference; its minimum is
    exact whatever ``below_m``)."""
    ids = list(poses)
    pts = [(poses[r][0], poses[r][1]) for r in ids]
    contact: list[tuple[str, str]] = []
    best = math.inf
    limit = 2.0 * radius
    for a in range(len(ids)):
        ax, ay = pts[a]
        for b in range(a + 1, len(ids)):
            d = math.hypot(pts[b][0] - ax, pts[b][1] - ay)
            if d < best:
                best = d
            if d < limit:
                contact.append((ids[a], ids[b]))
    return contact, best


def obstacle_gaps(poses: Mapping[str, Sequence[float]], obstacles: ObstacleIndex,
                  radius: float, below_m: float = math.inf) -> dict[str, float]:
    """Per robot, the gap (m) between its disc and the nearest obstacle cell (< 0:
    contact), for every robot whose gap is below ``max(below_m, 0)``; others may be
    left out.

    The caller passes its running minimum clearance: a robot farther from every
    cell than that is neither a contact nor a new minimum, so only the cells within
    it are looked at (or every cell, if they are fewer). Without the bound, each
    robot looked at the 7 × 7 cells round it, and at every cell when none of those
    was occupied: at 1,000 robots the costliest step of a tick. World no longer
    measures every robot each tick (:class:`~swarm.model.contact_list.ClearanceList`,
    whose reference and benchmark baseline this is).
    """
    if not len(obstacles):
        return {}
    limit = max(below_m, 0.0) + radius
    robots: Sequence[str] = list(poses)
    if len(robots) > GRID_FROM_ROBOTS and len(obstacles) <= VECTOR_CELLS_MAX:
        # numpy finds those that may be below the limit, math.hypot measures them
        xy = np.array([(p[0], p[1]) for p in poses.values()], dtype=float)
        close = np.flatnonzero(obstacles.distances(xy) < limit * HYPOT_ULPS)
        robots = [robots[k] for k in close.tolist()]
    gaps: dict[str, float] = {}
    for r in robots:
        p = poses[r]
        d = obstacles.distance_below(p[0], p[1], limit)
        if d < limit:
            gaps[r] = d - radius
    return gaps
