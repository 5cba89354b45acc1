"""Collision checks: robot–robot (discs) and robot–obstacle (disc vs 1 m cell)."""

from __future__ import annotations

import numpy as np

from swarm.model.grid import point_to_cells_distance


def pairwise_centre_distances(positions: np.ndarray) -> np.ndarray:
    """Condensed upper-triangle centre distances for N×2 positions."""
    n = len(positions)
    if n < 2:
        return np.empty(0)
    i, j = np.triu_indices(n, k=1)
    return np.hypot(positions[i, 0] - positions[j, 0], positions[i, 1] - positions[j, 1])


def robot_pairs_in_contact(positions: np.ndarray, radius: float) -> list[tuple[int, int]]:
    """Index pairs whose discs of ``radius`` overlap (centre distance < 2r)."""
    n = len(positions)
    if n < 2:
        return []
    i, j = np.triu_indices(n, k=1)
    d = pairwise_centre_distances(positions)
    hit = d < 2.0 * radius
    return [(int(a), int(b)) for a, b in zip(i[hit], j[hit], strict=True)]


def obstacle_gaps(positions: np.ndarray, obstacles: np.ndarray, radius: float) -> np.ndarray:
    """Per robot, the gap between its disc and the nearest obstacle cell (<0: contact)."""
    if len(obstacles) == 0:
        return np.full(len(positions), np.inf)
    return np.array([point_to_cells_distance(x, y, obstacles).min() - radius
                     for x, y in positions[:, :2]])
