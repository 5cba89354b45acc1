"""The in-process reference run: every role in one process, same model code.

The lockstep is the one the distributed run follows (docs/architecture.md):
on tick k world checks collisions and completion on the poses of tick k, each
controller computes its command for tick k from those poses, and world
integrates to tick k + 1.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from swarm.config import Config
from swarm.model.controllers import FollowerController, make_leader, plan_for
from swarm.model.world import World


@dataclass
class Trajectory:
    """Per-tick record of a run: poses[k, i] = (x, y, θ) of robot_ids[i] at tick k."""

    robot_ids: list[str]
    dt: float
    poses: list[np.ndarray] = field(default_factory=list)
    commands: list[np.ndarray] = field(default_factory=list)

    def as_array(self) -> np.ndarray:
        return np.array(self.poses)


@dataclass
class RunOutcome:
    completed: bool
    ticks: int
    sim_time_s: float
    wall_time_s: float
    world: World
    path: list[tuple[float, float]]
    trajectory: Trajectory
    events: list[dict] = field(default_factory=list)


def run_in_process(cfg: Config, progress: Callable[[World], None] | None = None,
                   record: bool = True) -> RunOutcome:
    """Run the whole experiment in this process and return its outcome."""
    wall0 = time.perf_counter()
    path = plan_for(cfg)
    leader = make_leader(cfg, path)
    followers = [FollowerController.from_config(cfg, i) for i in range(len(cfg.followers))]
    world = World.from_config(cfg)
    ids = list(world.poses)
    traj = Trajectory(ids, cfg.sim.dt)
    max_ticks = round(cfg.sim.max_time_s / cfg.sim.dt)
    completed = False
    while True:
        world.check_collisions()
        if record:
            traj.poses.append(np.array([world.poses[r] for r in ids]))
        if world.done():
            completed = True
            break
        if world.tick >= max_ticks:
            break
        commands = {"leader": leader.command(world.poses["leader"])}
        for f in followers:
            commands[f.robot_id] = f.command(world.poses)
        if record:
            traj.commands.append(np.array([commands[r] for r in ids]))
        world.step(commands)
        if progress is not None:
            progress(world)
    return RunOutcome(completed, world.tick, world.time, time.perf_counter() - wall0,
                      world, path, traj)
