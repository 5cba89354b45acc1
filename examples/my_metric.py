"""A metric of one's own (docs/metrics.md): how close the followers came to each other.

Name it in a config, ``[metrics] plugins = ["examples.my_metric:closest_followers"]``
(run from the repository's folder, or put the module on PYTHONPATH); its numbers
appear in ``result.json`` (``metrics``), the result table and ``swarm.run(...).metrics``.
"""

from __future__ import annotations

import math

import numpy as np


def closest_followers(*, trajectory, scenario):
    """The smallest centre distance of two followers over the run (m), and the tick."""
    followers = [i for i, r in enumerate(trajectory.robot_ids) if r != "leader"]
    best, when = math.inf, -1
    for k in range(len(trajectory.ticks)):
        xy = trajectory.poses[k, followers, :2]
        xy = xy[~np.isnan(xy[:, 0])]  # a joiner is NaN before it joins
        if len(xy) < 2:
            continue
        gaps = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        gaps[np.diag_indices(len(xy))] = math.inf
        if gaps.min() < best:
            best, when = float(gaps.min()), int(trajectory.ticks[k])
    return {"closest_followers_m": best if math.isfinite(best) else math.nan,
            "closest_followers_t_s": when * trajectory.dt_s if when >= 0 else math.nan}
