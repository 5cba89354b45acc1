"""Per-robot controllers built from a config: the leader and each follower.

A controller sees only what a process on the bus sees: the poses of tick k
(its own and the others'), and returns the command for tick k.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from swarm.config import Config
from swarm.model.apf import apf_command, choose_swirl_sign
from swarm.model.formation import formation_slot
from swarm.model.gotopose import LeaderController
from swarm.model.grid import OccupancyGrid, plan_path
from swarm.model.guidance import LineOfSightGuide
from swarm.model.kinematics import Pose
from swarm.model.obstacles import ObstacleIndex

Command = tuple[float, float]


def plan_for(cfg: Config) -> list[tuple[float, float]]:
    """The A* waypoints from the leader's start to its goal (the planner's job)."""
    grid = OccupancyGrid.from_bounds(cfg.bounds, cfg.world.obstacles, cfg.inflation)
    return plan_path(grid, cfg.leader.start[:2], cfg.leader.goal[:2], cfg.planner.connectivity)


def make_leader(cfg: Config, waypoints: Sequence[Sequence[float]]) -> LeaderController:
    return LeaderController(waypoints, cfg.leader.goal[2], cfg.gains())


class FollowerController:
    """Algorithm 1 for one follower, given everybody's poses of the tick."""

    def __init__(self, cfg: Config, robot_id: str, d: float, phi: float) -> None:
        self.robot_id = robot_id
        self.d = d
        self.phi = phi
        self.params = cfg.apf_params()
        self.obstacles = ObstacleIndex(cfg.world.obstacles)
        self.swirl_sign: float | None = None  # kept while any obstacle is within ε0
        self.guide: LineOfSightGuide | None = None
        if cfg.apf.guidance == "line_of_sight" and len(self.obstacles):
            grid = OccupancyGrid.from_bounds(cfg.bounds, cfg.world.obstacles, cfg.inflation)
            self.guide = LineOfSightGuide(grid, self.obstacles, cfg.world.robot_radius)

    @classmethod
    def from_config(cls, cfg: Config, index: int) -> FollowerController:
        f = cfg.followers[index]
        return cls(cfg, cfg.follower_ids[index], f.d, f.phi)

    @classmethod
    def for_robot(cls, cfg: Config, robot: str) -> FollowerController:
        """The controller of a follower of the config or of a scheduled join."""
        slot = cfg.slot_of(robot)
        if slot is None:
            raise KeyError(f"{robot!r} is no follower of this config")
        return cls(cfg, robot, *slot)

    def slot(self, leader: Pose) -> tuple[float, float]:
        return formation_slot(leader, self.d, self.phi)

    def command(self, poses: Mapping[str, Pose]) -> Command:
        me = poses[self.robot_id]
        others = [p for rid, p in poses.items() if rid != self.robot_id]
        leader = poses["leader"]
        slot = self.slot(leader)
        if self.guide is not None and math.hypot(slot[0] - me[0], slot[1] - me[1]) > \
                self.params.stop_tolerance:
            slot = self.guide.target((me[0], me[1]), slot)
        lean = choose_swirl_sign(me, slot, self.obstacles, self.params)
        if lean is None:
            self.swirl_sign = None
        elif self.swirl_sign is None:
            self.swirl_sign = lean
        return apf_command(me, slot, self.obstacles, others, self.params, leader[2],
                           self.swirl_sign or 1.0)
