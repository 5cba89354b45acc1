"""An agent's observation vector: what a follower law sees, as one fixed-size array.

:func:`observation_vector` builds it from the :class:`Observation` a law is handed
(docs/laws.md), so the RL environment (training) and :class:`swarm.env.PolicyLaw`
(a run, in-process or distributed) give a policy the same numbers from the same
poses: those that came over its faulty link, with the run's pose noise on them.

Everything but its own pose is in the agent's frame: origin at its centre, x
along its heading (a point p is R(−θ)(p − p_me)). The robots within the sensing
radius and the obstacle cells near it fill a fixed number of rows each, nearest
first (ties in the clock's order); a row's mask is 1 if it holds one, and a row
without one is zeros. Layout (docs/integrations.md, "RL environment"):

====================  ==========================================================
``seen``              1: poses have arrived over its link (0: none yet, or its
                      reference is not in the world; the rest is zeros)
``age_s``             how old those poses are, (tick − obs_tick)·dt (s)
``x, y, cos, sin``    its own pose, in the map's frame (m; heading θ)
``ref_x, ref_y``      its reference's position (m) ...
``ref_cos, ref_sin``  ... and heading relative to its own, cos/sin(θ_ref − θ)
``slot_x, slot_y``    where its slot is now (m)
``d, phi``            its slot: distance (m) and angle (rad) behind the reference
``nbr{i}_*``          ``max_neighbours`` rows (mask, x, y, cos, sin): another robot
                      within ``sensing_radius_m``, its heading relative to its own
``obs{j}_*``          ``max_obstacles`` rows (mask, x, y, dist): the nearest point
                      of a cell within ``sensing_radius_m`` and its distance (m)
====================  ==========================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import itemgetter

import numpy as np

from swarm.model.laws.contract import Observation

#: The fields before the rows of neighbours and obstacles, in order.
HEAD = ("seen", "age_s", "x", "y", "cos", "sin", "ref_x", "ref_y", "ref_cos", "ref_sin",
        "slot_x", "slot_y", "d", "phi")
NEIGHBOUR = ("mask", "x", "y", "cos", "sin")
OBSTACLE = ("mask", "x", "y", "dist")
_first, _third = itemgetter(0), itemgetter(2)
#: Most rows of either kind (a vector of 64 + 64 rows is 590 numbers).
MAX_ROWS = 64


@dataclass(frozen=True)
class ObsLayout:
    """How many rows of neighbours and of obstacle cells an observation vector has."""

    max_neighbours: int = 6
    max_obstacles: int = 6

    def __post_init__(self) -> None:
        for name in ("max_neighbours", "max_obstacles"):
            value = getattr(self, name)
            if type(value) is not int or not 0 <= value <= MAX_ROWS:
                raise ValueError(f"{name}: must be an integer from 0 to {MAX_ROWS} "
                                 f"(got {value!r})")

    @property
    def size(self) -> int:
        """The vector's length."""
        return len(HEAD) + len(NEIGHBOUR) * self.max_neighbours + \
            len(OBSTACLE) * self.max_obstacles

    def names(self) -> list[str]:
        """Every entry's name, in order (``nbr0_x``, ``obs2_dist``, ...)."""
        return [*HEAD,
                *(f"nbr{i}_{f}" for i in range(self.max_neighbours) for f in NEIGHBOUR),
                *(f"obs{j}_{f}" for j in range(self.max_obstacles) for f in OBSTACLE)]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of every entry (float32): masks in [0, 1], cosines and sines in
        [−1, 1], ages and distances ≥ 0, the rest unbounded."""
        names = self.names()
        low = np.full(len(names), -np.inf, dtype=np.float32)
        high = np.full(len(names), np.inf, dtype=np.float32)
        for i, name in enumerate(names):
            field = name.rsplit("_", 1)[-1] if name not in HEAD[:2] else name
            if field in ("seen", "mask"):
                low[i], high[i] = 0.0, 1.0
            elif field in ("cos", "sin"):
                low[i], high[i] = -1.0, 1.0
            elif field in ("age_s", "dist"):
                low[i] = 0.0
        return low, high


def observation_vector(obs: Observation | None, layout: ObsLayout) -> np.ndarray:
    """The observation vector (float32, ``layout.size``) of ``obs`` (None: nothing
    seen, all zeros)."""
    return np.array(observation_values(obs, layout), dtype=np.float32)


def observation_values(obs: Observation | None, layout: ObsLayout) -> list[float]:
    """:func:`observation_vector`'s entries as Python floats (the environment makes one
    array of every agent's)."""
    if obs is None:
        return [0.0] * layout.size
    x, y, theta = obs.me
    c, s = math.cos(theta), math.sin(theta)
    rx, ry, rth = obs.reference
    sx, sy = obs.slot
    values = [1.0, (obs.tick - obs.obs_tick) * obs.dt, x, y, c, s,
              c * (rx - x) + s * (ry - y), c * (ry - y) - s * (rx - x),
              math.cos(rth - theta), math.sin(rth - theta),
              c * (sx - x) + s * (sy - y), c * (sy - y) - s * (sx - x), obs.d, obs.phi]
    k, m = layout.max_neighbours, layout.max_obstacles
    if k:
        reach, hypot = obs.sensing_radius_m, math.hypot
        # the robots of obs.neighbours (centre within the sensing radius, hypot <= r, in
        # the clock's order), without making its dict: near_poses may give more
        near = [(d, p) for p in obs.near_poses(reach)
                if (d := hypot(p[0] - x, p[1] - y)) <= reach]
        if len(near) > 1:
            near.sort(key=_first)  # stable: ties stay in the clock's order
        for _, (px, py, pth) in near[:k]:
            values += (1.0, c * (px - x) + s * (py - y), c * (py - y) - s * (px - x),
                       math.cos(pth - theta), math.sin(pth - theta))
        values += [0.0] * (len(NEIGHBOUR) * max(0, k - len(near)))
    if m:
        cells = sorted(obs.obstacles, key=_third)[:m]
        for qx, qy, dist in cells:
            values += (1.0, c * (qx - x) + s * (qy - y), c * (qy - y) - s * (qx - x), dist)
        values += [0.0] * (len(OBSTACLE) * (m - len(cells)))
    return values
