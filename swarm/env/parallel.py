"""The PettingZoo ``ParallelEnv`` of a swarm config: one agent per follower.

Built on :class:`swarm.env.episode.Episode` (the run's lockstep, faults and noise)
and the law contract (an agent's observation vector is
:func:`~swarm.env.observation.observation_vector` of the :class:`Observation` its
law would get; its action is what that law would return). Spaces, reward,
termination and seeding: docs/integrations.md, "RL environment".

- ``reset(seed=s)``: the episode's run seed is ``s`` (the seed every fault and
  noise draw is hashed from, as ``sim.seed`` is a run's); ``reset()`` without
  one takes the config's ``sim.seed`` the first time and the last seed + 1 after.
  The same seed gives the same episode, bit for bit. ``options`` is unused.
- An agent is terminated when it comes into contact with a robot or a cell (its
  robot then holds still, an obstacle for the others) or when its action is no
  command (NaN: a law fault); every agent is terminated when the run converges
  (the stop rule of docs/laws.md, over the robots still driven) and truncated at
  ``max_time_s``.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv  # type: ignore[import-untyped]  # ships no py.typed

from swarm.config import Config, ConfigError, load_config, to_scenario
from swarm.env.episode import Episode
from swarm.env.observation import observation_values
from swarm.env.options import EnvOptions, env_options
from swarm.model.controllers import plan_for
from swarm.model.kinematics import wrap_angle
from swarm.model.lockstep import Ending


class SwarmParallelEnv(ParallelEnv[str, np.ndarray, np.ndarray]):  # type: ignore[misc]  # its base is Any
    """The formation of ``config`` (a TOML path or a :class:`Config`) as a
    PettingZoo parallel environment, with ``options`` (:class:`EnvOptions`)."""

    metadata: ClassVar[dict[str, Any]] = {"name": "swarm_formation_v0", "render_modes": []}

    def __init__(self, config: Config, options: EnvOptions) -> None:
        sc = to_scenario(config)
        if options.max_time_s is not None:
            sc = dataclasses.replace(sc, max_time_s=options.max_time_s)
        self.scenario = sc
        self.options = options
        self.layout = options.layout
        self.render_mode = None
        self.path = plan_for(sc)
        self.possible_agents = sc.follower_ids + sc.scheduled_join_ids
        self.agents: list[str] = []
        self.limits = (sc.apf.v_max, sc.apf.omega_max)
        low, high = self.layout.bounds()
        top = np.array(self.limits, dtype=np.float32)
        # one object per agent, the same on every call (seeding one seeds its own)
        self._observation_spaces = {a: spaces.Box(low, high, dtype=np.float32)
                                    for a in self.possible_agents}
        self._action_spaces = {a: spaces.Box(-top, top, dtype=np.float32)
                               for a in self.possible_agents}
        self.run_seed = config.sim.seed
        self._seeded = False
        self.episode: Episode | None = None

    def observation_space(self, agent: str) -> spaces.Box:
        """The observation vector's space (``layout.size`` float32)."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        """(v m/s, ω rad/s) within the followers' limits (``[apf] v_max``, ``omega_max``)."""
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """A new episode under run seed ``seed`` (module docstring)."""
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ConfigError(f"reset: seed: must be an integer >= 0 (got {seed!r})")
            self.run_seed = int(seed)
        elif self._seeded:
            self.run_seed += 1
        self._seeded = True
        self.episode = ep = Episode(self.scenario, self.path, self.run_seed,
                                    self.possible_agents)
        self.agents = [] if ep.ending is not None else \
            [a for a in self.possible_agents if a in ep.observed]
        w = ep.lockstep.world
        infos = {a: self._info(a, *_formation_error(w, a)) for a in self.agents}
        return self._observations(self.agents), infos

    def step(self, actions: Mapping[str, Any]) -> tuple[
            dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool],
            dict[str, dict[str, Any]]]:
        """Every live agent's action, (v, ω); one tick of the run."""
        ep = self.episode
        if ep is None or not self.agents:
            raise RuntimeError("step: no episode is running: call reset()")
        commands = self._commands(actions)
        before = self.agents
        ending = ep.advance(commands)
        hit, faulted = self._hits(ep)
        had = set(before)
        live = before + [a for a in self.possible_agents if a in ep.observed and a not in had]
        over = ending is not None
        timeout = ending is not None and not ending.completed and \
            ep.lockstep.tick >= ep.lockstep.max_ticks
        o, w = self.options, ep.lockstep.world
        rewards: dict[str, float] = {}
        terminations: dict[str, bool] = {}
        infos: dict[str, dict[str, Any]] = {}
        for a in live:
            rho, heading = _formation_error(w, a)
            contact, fault = hit.get(a), faulted.get(a)
            rewards[a] = -(o.formation_weight * rho + o.heading_weight * heading +
                           o.control_weight * self._control_cost(commands.get(a)) +
                           (o.collision_penalty if contact is not None else 0.0))
            terminations[a] = (over and not timeout) or contact is not None or \
                fault is not None
            if terminations[a] and not over:
                ep.finish(a)
            infos[a] = self._info(a, rho, heading, contact, fault, ending)
        truncations = dict.fromkeys(live, timeout)
        self.agents = [a for a in live if not (terminations[a] or timeout)]
        return self._observations(live), rewards, terminations, truncations, infos

    # -- helpers -------------------------------------------------------------------
    def _commands(self, actions: Mapping[str, Any]) -> dict[str, tuple[float, float]]:
        live = set(self.agents)
        out: dict[str, tuple[float, float]] = {}
        for agent, action in actions.items():
            if agent not in live:
                raise ValueError(f"step: actions: {agent!r} is not a live agent "
                                 f"(live: {', '.join(self.agents)})")
            if not (type(action) is tuple and len(action) == 2) and np.shape(action) != (2,):
                raise ValueError(f"step: actions[{agent!r}]: want (v, omega), got shape "
                                 f"{np.shape(action)}")
            out[agent] = (float(action[0]), float(action[1]))
        return out

    def _hits(self, ep: Episode) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Any]]]:
        """The agents that came into contact on this step, and those at fault."""
        hit: dict[str, dict[str, Any]] = {}
        faulted: dict[str, dict[str, Any]] = {}
        agents = ep.controllers
        for kind, body in ep.events:
            if kind == "collision":
                for robot in (body["a"], body["b"]):
                    if robot in agents:
                        hit.setdefault(robot, body)
            elif kind == "law_fault" and body["robot"] in agents:
                faulted[body["robot"]] = body
        return hit, faulted

    def _control_cost(self, action: tuple[float, float] | None) -> float:
        """(v / v_max)² + (ω / ω_max)² of the action clipped to the action space (0:
        none given; 2 for a NaN, whose law fault ends the agent)."""
        if action is None:
            return 0.0
        v_max, w_max = self.limits
        v = max(-v_max, min(v_max, action[0])) / v_max
        om = max(-w_max, min(w_max, action[1])) / w_max
        return v * v + om * om if math.isfinite(v + om) else 2.0

    def _info(self, agent: str, rho: float, heading: float,
              hit: dict[str, Any] | None = None, fault: dict[str, Any] | None = None,
              ending: Ending | None = None) -> dict[str, Any]:
        ep = self.episode
        assert ep is not None
        obs = ep.observed.get(agent)
        info: dict[str, Any] = {"tick": ep.lockstep.tick, "formation_error_m": rho,
                                "heading_error_rad": heading,
                                "obs_tick": -1 if obs is None else obs.obs_tick}
        if hit is not None:
            info["collision"] = {"with": hit["b"] if hit["a"] == agent else hit["a"]}
        if fault is not None:
            info["law_fault"] = fault["reason"]
        if ending is not None:
            info["ending"] = {"completed": ending.completed, "reason": ending.reason}
        return info

    def _observations(self, agents: list[str]) -> dict[str, np.ndarray]:
        """Every agent's vector: a row of one new array (one conversion a step)."""
        observed = self.episode.observed  # type: ignore[union-attr]  # reset() made it
        flat: list[float] = []
        for agent in agents:
            flat += observation_values(observed.get(agent), self.layout)
        rows = np.array(flat, dtype=np.float32).reshape(len(agents), self.layout.size)
        return dict(zip(agents, rows, strict=True))

    def close(self) -> None:
        """Nothing to release (the episode is in this process)."""
        self.episode = None


def _formation_error(world: Any, agent: str) -> tuple[float, float]:
    """(distance m to its slot, |its heading − its reference's| rad), from the truth;
    (0, 0) while its reference is not in the world."""
    rho = world.distance_to_target(agent)
    if not math.isfinite(rho):
        return 0.0, 0.0
    ref = world.poses[world.slots[agent].reference]
    return rho, abs(wrap_angle(ref[2] - world.poses[agent][2]))


def parallel_env(config: str | os.PathLike[str] | Config = "configs/exp7.toml",
                 **options: Any) -> SwarmParallelEnv:
    """The environment of ``config`` (a TOML path, or a :class:`Config`) with
    ``options`` (:class:`EnvOptions`' fields); a one-line :class:`ConfigError` for a
    bad config or option."""
    opts = env_options(options)
    cfg = config if isinstance(config, Config) else load_config(os.fspath(config))
    return SwarmParallelEnv(cfg, opts)
