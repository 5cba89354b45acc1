"""The in-process reference run: every role in one process, same model code.

The lockstep and the fault layer are the distributed run's (see
docs/architecture.md): on tick k world checks collisions and completion on the
poses of tick k; each controller computes its command for tick k from the
newest poses that reached it over its simulated link; world applies the newest
command that reached it and integrates to tick k + 1. ``sink`` receives the
messages the distributed run would put on the bus, byte for byte, so both can
be logged and compared.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from swarm.bus.codec import clock_msg, cmd_msg, encode, pose_msg
from swarm.config import Config
from swarm.model.controllers import plan_for
from swarm.model.lockstep import Lockstep
from swarm.model.runtime import ObservingController, follower_observer, leader_observer
from swarm.model.world import World

#: sink(key leaf, sim time s, payload bytes), e.g. ("pose/f1", 1.25, b"...")
Sink = Callable[[str, float, bytes], None]


@dataclass
class Trajectory:
    """Per-tick record of a run: poses[k, i] = (x, y, θ) of robot_ids[i] at tick k."""

    robot_ids: list[str]
    dt: float
    poses: list[np.ndarray] = field(default_factory=list)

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
    reason: str = ""
    done: dict = field(default_factory=dict)


def make_controllers(cfg: Config, path: list[tuple[float, float]], seed: int
                     ) -> list[ObservingController]:
    """The leader, every follower and every follower of a scheduled join."""
    return [leader_observer(cfg, path, seed)] + [
        follower_observer(cfg, robot, seed)
        for robot in cfg.follower_ids + cfg.scheduled_join_ids]


def run_in_process(cfg: Config, progress: Callable[[World], None] | None = None,
                   record: bool = True, seed: int | None = None,
                   sink: Sink | None = None) -> RunOutcome:
    """Run the whole experiment in this process and return its outcome."""
    wall0 = time.perf_counter()
    seed = cfg.sim.seed if seed is None else seed
    path = plan_for(cfg)
    controllers = make_controllers(cfg, path, seed)
    step = Lockstep(cfg, seed)
    world = step.world
    traj = Trajectory(list(world.poses), cfg.sim.dt)
    events: list[dict] = []

    def emit(kind: str, body: dict) -> None:
        t = world.time
        events.append({"kind": kind, "t": t, "tick": world.tick, **body})
        if sink is not None:
            sink(f"event/{kind}", t, encode({"t": t, "tick": world.tick, **body}))

    if sink is not None:
        emit("start", {"robots": list(world.poses)})
        sink("path/leader", 0.0, encode({"t": 0.0, "robot": "leader",
                                         "points": [list(p) for p in path]}))
    while True:
        t = world.time
        for kind, body in step.begin_tick():
            emit(kind, body)
        if sink is not None:
            for r, pose in world.poses.items():
                sink(f"pose/{r}", t, pose_msg(world.tick, t, pose, step.notes.get(r)))
            sink("clock", t, clock_msg(world.tick, t, world.poses))
        if record and len(world.poses) == len(traj.robot_ids):
            traj.poses.append(np.array([world.poses[r] for r in traj.robot_ids]))
        # Every controller answers every clock that holds its robot, the last one
        # too (as on the bus).
        received = {}
        for c in controllers:
            if c.robot not in world.poses:
                continue
            (v, w), info = c.step(world.tick, t, dict(world.poses))
            received[c.robot] = (v, w)
            if sink is not None:
                sink(f"cmd/{c.robot}", t, cmd_msg(world.tick, t, v, w, info))
        ending = step.ending()
        if ending is not None:
            break
        for kind, body in step.step(received):
            emit(kind, body)
        if progress is not None:
            progress(world)
    done = step.done_payload(ending)
    if sink is not None:
        sink("event/done", world.time, encode({"t": world.time, "tick": world.tick, **done}))
    return RunOutcome(ending.completed, world.tick, world.time, time.perf_counter() - wall0,
                      world, path, traj, events, ending.reason, done)
