"""Synthetic scenarios beyond the paper's seven (benchmarks, property tests)."""

from __future__ import annotations

import math
from typing import Any


def column_scenario(n_followers: int, obstacles: bool = True) -> dict[str, Any]:
    """A config document: a leader and ``n_followers`` in rows of a wedge behind it.

    Followers sit in ranks of up to 4 (1.2 m apart laterally, 1.2 m between
    ranks), all starting in their slots behind the leader, which drives 10 m
    east past a 2-cell wall.
    """
    followers = []
    for i in range(n_followers):
        rank, file = divmod(i, 4)
        back = 1.2 * (rank + 1)
        lateral = (file - 1.5) * 1.2
        d = math.hypot(back, lateral)
        phi = math.atan2(lateral, back)
        followers.append({"start": [-back, lateral, 0.0], "d": d, "phi": phi})
    return {
        "name": f"column{n_followers}",
        "sim": {"max_time_s": 400.0},
        "world": {"obstacles": [[5.5, 5.5], [5.5, 6.5]] if obstacles else []},
        "leader": {"start": [0.5, 0.5, 0.0], "goal": [10.5, 0.5, 0.0]},
        "followers": followers,
    }
