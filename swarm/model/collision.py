"""Collision checks: robot–robot (discs) and robot–obstacle (disc vs 1 m cell)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from swarm.model.obstacles import ObstacleIndex


def robot_contacts(poses: Mapping[str, Sequence[float]], radius: float
                   ) -> tuple[list[tuple[str, str]], float]:
    """Pairs whose discs overlap (centre distance < 2r), and the smallest centre distance."""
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
