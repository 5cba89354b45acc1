"""A follower law of your own, in twenty lines: go to the slot, turn, stop.

Run it:   swarm up configs/exp2.toml --in-process --law examples.my_law:GoToSlot
(from the repository's folder: a module:attr law is looked up there too).
Contract: docs/laws.md. Copy this file, change command(), keep the signature.
"""

import math


class GoToSlot:
    """Drive straight at the slot (gain k, 1/s), slowing as the heading error grows.
    It ignores obstacles and the other robots: the run counts what it hits."""

    def __init__(self, *, robot_id, params):
        self.k = float(params.get("k", 0.5))
        if not self.k > 0:
            raise ValueError(f"k must be > 0 (got {self.k})")

    def command(self, obs):
        (x, y, theta), (sx, sy) = obs.me, obs.slot
        rho = math.hypot(sx - x, sy - y)
        if rho < 0.005:  # in the slot: face the way its reference faces
            return 0.0, 2.0 * math.remainder(obs.reference[2] - theta, math.tau)
        err = math.remainder(math.atan2(sy - y, sx - x) - theta, math.tau)
        return self.k * rho * max(0.0, math.cos(err)), 2.0 * err
