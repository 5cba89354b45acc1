"""The environment's options: the observation layout, the reward's weights, the time.

``swarm.env.parallel_env(config, **options)`` takes these by name; an unknown one
or a value of the wrong kind is one line, ``parallel_env: NAME: reason``
(:class:`swarm.config.ConfigError`, a ``ValueError``).

The reward of an agent for one step, from world's true poses after it (not the
noisy ones its law sees):

    r = − formation_weight · ρ − heading_weight · |Δθ|
        − control_weight · ((v / v_max)² + (ω / ω_max)²) − collision_penalty · [hit]

ρ (m) is its distance to its slot, Δθ (rad) its heading less its reference's,
(v, ω) its action clipped to the action space, and [hit] is 1 on the step on
which it comes into contact with a robot or an obstacle cell (that ends it).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from swarm.config import ConfigError
from swarm.env.observation import MAX_ROWS, ObsLayout


@dataclass(frozen=True)
class EnvOptions:
    """What ``parallel_env`` takes besides the config (module docstring).

    ``max_neighbours``, ``max_obstacles``: rows of the observation vector;
    ``formation_weight`` (1/m), ``heading_weight`` (1/rad), ``control_weight``,
    ``collision_penalty``: the reward's weights, each ≥ 0; ``max_time_s``: an
    episode is truncated at this simulated time (s; None: the config's
    ``sim.max_time_s``).
    """

    max_neighbours: int = ObsLayout.max_neighbours
    max_obstacles: int = ObsLayout.max_obstacles
    formation_weight: float = 1.0
    heading_weight: float = 0.1
    control_weight: float = 0.01
    collision_penalty: float = 10.0
    max_time_s: float | None = None

    @property
    def layout(self) -> ObsLayout:
        """The observation vector's layout."""
        return ObsLayout(self.max_neighbours, self.max_obstacles)


_WEIGHTS = ("formation_weight", "heading_weight", "control_weight", "collision_penalty")


def env_options(given: Mapping[str, Any], where: str = "parallel_env") -> EnvOptions:
    """``given`` (name -> value) as :class:`EnvOptions`; a one-line
    :class:`ConfigError` (``where: NAME: reason``) for a bad one."""
    known = [f.name for f in dataclasses.fields(EnvOptions)]
    for name, value in given.items():
        if name not in known:
            raise ConfigError(f"{where}: {name}: unknown option (known: {', '.join(known)})")
        problem = _problem(name, value)
        if problem is not None:
            raise ConfigError(f"{where}: {name}: {problem} (got {value!r})")
    values: dict[str, Any] = {
        k: float(v) if k in _WEIGHTS or (k == "max_time_s" and v is not None) else v
        for k, v in given.items()}
    return EnvOptions(**values)


def _problem(name: str, value: Any) -> str | None:
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if name in ("max_neighbours", "max_obstacles"):
        ok = type(value) is int and 0 <= value <= MAX_ROWS
        return None if ok else f"must be an integer from 0 to {MAX_ROWS}"
    if name == "max_time_s":
        if value is None or (number and math.isfinite(value) and value > 0):
            return None
        return "must be a number of seconds > 0, or None (the config's)"
    if number and math.isfinite(value) and value >= 0:
        return None
    return "must be a finite number >= 0"
