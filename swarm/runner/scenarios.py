"""Scenarios beyond the paper's seven, as ordinary config documents.

``grid_scenario(n)``: a leader and ``n`` followers in a grid formation (ranks of
``width`` followers, 1.2 m apart across and between ranks, behind the leader),
which must pass two pillars beside its path on a straight run; the followers
start scattered over a field behind the start (seeded, at least 0.8 m apart,
none in its slot). ``swarm scenario grid --followers N`` writes one.

The run's ``sim.max_time_s`` grows with the formation: the leader's straight run is
twice the formation's depth (so that its rear rank passes the pillars too), and it
takes at least that run over the leader's ``v_max`` (the config default) to drive
it; the time allowed is :data:`TIME_ALLOWANCE` times that, and never below the
default's 600 s. At 10,000 robots the run is 242 m, 808 s at 0.3 m/s: a fixed
600 s ended every such run "not converged" by construction.
"""

from __future__ import annotations

import math
import random
from typing import Any

from swarm.config import LeaderSection, SimSection
from swarm.model.scenario import MAX_ROBOTS

#: Spacing of the grid formation, across and between ranks (m): above the 1.0 m that
#: keeps every slot outside its neighbours' 0.8 m repulsion (configs/README.md).
SPACING_M = 1.2
#: Closest two scattered starts may be (m): the robot–robot influence distance.
START_GAP_M = 0.8
#: The time a grid run is allowed, as a multiple of its leader's run at full speed:
#: the 1,000-follower grid converges 1.03 times its leader's 264 s (273 s).
TIME_ALLOWANCE = 2.0


def time_allowed_s(run_m: float) -> float:
    """``sim.max_time_s`` for a leader's straight run of ``run_m`` (see the module)."""
    leader_v_max = float(LeaderSection.model_fields["v_max"].default)
    default_s = float(SimSection.model_fields["max_time_s"].default)
    return max(default_s, 100.0 * math.ceil(TIME_ALLOWANCE * run_m / leader_v_max / 100.0))


def grid_width(n: int) -> int:
    """Followers per rank: about the square root, so the grid is roughly square."""
    return max(1, min(n, math.ceil(math.sqrt(n))))


def grid_slots(n: int) -> list[tuple[float, float]]:
    """(d m, φ rad) of the n slots, rank by rank behind the leader."""
    width = grid_width(n)
    slots = []
    for i in range(n):
        rank, file = divmod(i, width)
        back = SPACING_M * (rank + 1)
        lateral = (file - (width - 1) / 2) * SPACING_M
        slots.append((math.hypot(back, lateral), math.atan2(lateral, back)))
    return slots


class StartCells:
    """The starts placed so far, by square cell of START_GAP_M: a new start is checked
    against the 3 × 3 cells round it, not every start (the same answer: a start closer
    than the gap is at most one cell away in x and in y), so 10,000 starts take
    seconds, not minutes."""

    def __init__(self) -> None:
        self._cells: dict[tuple[int, int], list[tuple[float, float]]] = {}

    @staticmethod
    def _cell(p: tuple[float, float]) -> tuple[int, int]:
        return math.floor(p[0] / START_GAP_M), math.floor(p[1] / START_GAP_M)

    def add(self, p: tuple[float, float]) -> None:
        self._cells.setdefault(self._cell(p), []).append(p)

    def clear_of(self, p: tuple[float, float]) -> bool:
        """Whether ``p`` is at least START_GAP_M from every start placed."""
        cx, cy = self._cell(p)
        return all(math.dist(p, q) >= START_GAP_M
                   for dx in (-1, 0, 1) for dy in (-1, 0, 1)
                   for q in self._cells.get((cx + dx, cy + dy), ()))


def assign(starts: list[tuple[float, float]], slots: list[tuple[float, float]]
           ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """Pair scattered starts with slots so that few paths cross: slots by column
    (their side offset), the starts in as many bands of y, and within each the
    frontmost start to the slot nearest the leader (heading 0: +x is forwards)."""
    def lateral(slot: tuple[float, float]) -> float:
        return round(slot[0] * math.sin(slot[1]), 6)

    columns: dict[float, list[tuple[float, float]]] = {}
    for slot in slots:
        columns.setdefault(lateral(slot), []).append(slot)
    by_y = sorted(starts, key=lambda p: p[1])
    pairs, taken = [], 0
    for side in sorted(columns):
        column = sorted(columns[side], key=lambda s: s[0])  # nearest the leader first
        band = sorted(by_y[taken:taken + len(column)], key=lambda p: -p[0])
        taken += len(column)
        pairs += list(zip(band, column, strict=True))
    return pairs


def grid_scenario(n: int, seed: int = 0) -> dict[str, Any]:
    """The config document (see the module docstring)."""
    if not 1 <= n < MAX_ROBOTS:
        raise ValueError(f"--followers: want 1 to {MAX_ROBOTS - 1:,} (one run may have "
                         f"{MAX_ROBOTS:,} robots, the leader included; got {n:,})")
    width = grid_width(n)
    ranks = math.ceil(n / width)
    half_width = (width - 1) / 2 * SPACING_M
    y0 = math.floor(half_width + 6.0) + 0.5  # the path's cell-centre line
    depth = SPACING_M * (ranks + 1)
    x_start = math.floor(depth + 3.0) + 0.5
    run = max(20.0, 2 * depth)
    pillar_y = math.floor(y0 + half_width + 2.0) + 0.5
    obstacles = [[x_start + run / 2, pillar_y], [x_start + run / 2, 2 * y0 - pillar_y]]
    rng = random.Random(f"grid/{n}/{seed}")
    starts: list[tuple[float, float]] = []
    field_x = (0.5, x_start - 1.5)
    field_y = (y0 - half_width - 2.0, y0 + half_width + 2.0)
    taken = StartCells()
    taken.add((x_start, y0))  # the leader's
    while len(starts) < n:
        p = (round(rng.uniform(*field_x), 2), round(rng.uniform(*field_y), 2))
        if taken.clear_of(p):
            starts.append(p)
            taken.add(p)
    followers = [{"start": [x, y, 0.0], "d": round(d, 6), "phi": round(phi, 6)}
                 for (x, y), (d, phi) in assign(starts, grid_slots(n))]
    return {
        "name": f"swarm{n}",
        "description": f"{n} followers in a {width}-wide grid formation, scattered starts, "
                       "two pillars beside the path (swarm scenario grid)",
        "sim": {"max_time_s": time_allowed_s(run)},
        "world": {"obstacles": obstacles},
        "leader": {"start": [x_start, y0, 0.0], "goal": [x_start + run, y0, 0.0]},
        "followers": followers,
    }
