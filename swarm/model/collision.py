"""Collision checks: robot–robot (discs) and robot–obstacle (disc vs 1 m cell)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from swarm.model.neighbours import GRID_FROM_ROBOTS, pairs_within
from swarm.model.obstacles import ObstacleIndex

#: Cell of the contact check's neighbour grid (m): pairs closer than this are found
#: by the grid, the rare run whose robots are all farther apart by a plain loop.
CONTACT_CELL_M = 1.0


def robot_contacts(poses: Mapping[str, Sequence[float]], radius: float
                   ) -> tuple[list[tuple[str, str]], float]:
    """Pairs whose discs overlap (centre distance < 2r), and the smallest centre
    distance (m), by a neighbour grid (:func:`~swarm.model.neighbours.pairs_within`)."""
    if len(poses) <= GRID_FROM_ROBOTS:
        return robot_contacts_all_pairs(poses, radius)
    return pairs_within(poses, 2.0 * radius, max(2.0 * radius, CONTACT_CELL_M))


def robot_contacts_all_pairs(poses: Mapping[str, Sequence[float]], radius: float
                             ) -> tuple[list[tuple[str, str]], float]:
    """:func:`robot_contacts` by looking at every pair (the reference)."""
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
                  radius: float) -> dict[str, float]:
    """Per robot, the gap between its disc and the nearest obstacle cell (< 0: contact)."""
    if not len(obstacles):
        return {}
    return {r: obstacles.distance(p[0], p[1]) - radius for r, p in poses.items()}
