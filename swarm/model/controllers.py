"""Per-robot controllers of a scenario: the leader and each follower.

A controller sees only what a process on the bus sees: the poses of tick k
(its own and the others'), and returns the command for tick k.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import lru_cache

from swarm.model.apf import apf_command, choose_swirl_sign
from swarm.model.formation import formation_slot
from swarm.model.gotopose import LeaderController
from swarm.model.grid import OccupancyGrid, plan_path
from swarm.model.guidance import LineOfSightGuide
from swarm.model.kinematics import Pose
from swarm.model.neighbours import repellers
from swarm.model.obstacles import ObstacleIndex
from swarm.model.scenario import MapSpec, Scenario, Slot

#: (v m/s, ω rad/s)
Command = tuple[float, float]


def occupancy_grid(m: MapSpec) -> OccupancyGrid:
    """The planner's grid of a map: its bounds, cells inflated by ``inflation_m``."""
    return OccupancyGrid.from_bounds(m.bounds, m.obstacles, m.inflation_m)


@lru_cache(maxsize=4)
def map_indexes(m: MapSpec) -> tuple[ObstacleIndex, OccupancyGrid]:
    """The obstacle index and planner's grid of a map, built once for the planner and
    every follower of a process: neither changes once built (the index's array of its cells, made
    when first asked for, is the same whoever asks), and a run of 1,000 followers in
    one process spent a tenth of a 5 s run building 1,000 copies of them."""
    return ObstacleIndex(m.obstacles), occupancy_grid(m)


def plan_for(sc: Scenario) -> list[tuple[float, float]]:
    """The A* waypoints (m) from the leader's start to its goal (the planner's job)."""
    return plan_path(map_indexes(sc.map)[1], sc.leader_start[:2], sc.leader_goal[:2],
                     sc.map.connectivity)


def make_leader(sc: Scenario, waypoints: Sequence[Sequence[float]]) -> LeaderController:
    """The leader's go-to-pose controller (eqs. 4, 12, 15) along ``waypoints`` (m)."""
    return LeaderController(waypoints, sc.leader_goal[2], sc.gains)


class FollowerController:
    """Algorithm 1 for one follower with slot ``slot``, given everybody's poses of the tick.

    The run drives its followers through the law contract (:mod:`swarm.model.laws`,
    whose ``apf`` law gives this controller's commands bit for bit); this is the
    contract-free original, kept as that equality's reference and for benchmarks."""

    def __init__(self, sc: Scenario, robot_id: str, slot: Slot) -> None:
        self.robot_id = robot_id
        self.d = slot.d
        self.phi = slot.phi
        self.reference = slot.reference
        self.params = sc.apf
        self.obstacles, grid = map_indexes(sc.map)
        self.swirl_sign: float | None = None  # kept while any obstacle is within ε0
        self.guide: LineOfSightGuide | None = None
        if sc.apf.guidance == "line_of_sight" and len(self.obstacles):
            self.guide = LineOfSightGuide(grid, self.obstacles, sc.map.robot_radius_m)

    @classmethod
    def for_robot(cls, sc: Scenario, robot: str) -> FollowerController:
        """The controller of a follower of the scenario or of a scheduled join."""
        slot = sc.slot_of(robot)
        if slot is None:
            raise KeyError(f"{robot!r} is no follower of this scenario")
        return cls(sc, robot, slot)

    def slot(self, leader: Pose) -> tuple[float, float]:
        """Where this follower should be (x m, y m) for its reference's pose."""
        return formation_slot(leader, self.d, self.phi)

    def command(self, poses: Mapping[str, Pose]) -> Command:
        """The (v, ω) of this tick from every robot's pose (Algorithm 1)."""
        me = poses[self.robot_id]
        # the robots that can repel it: those within ε0, perhaps more, in poses' order
        others = repellers(poses, self.robot_id, me[0], me[1], self.params.eps0_robot)
        leader = poses[self.reference]
        slot = self.slot(leader)
        if self.guide is not None and math.hypot(slot[0] - me[0], slot[1] - me[1]) > \
                self.params.stop_tolerance:
            slot = self.guide.target((me[0], me[1]), slot)
        near = self.obstacles.near(me[0], me[1], self.params.eps0_obstacle)  # once a tick
        lean = choose_swirl_sign(me, slot, self.obstacles, self.params, near)
        if lean is None:
            self.swirl_sign = None
        elif self.swirl_sign is None:
            self.swirl_sign = lean
        return apf_command(me, slot, self.obstacles, others, self.params, leader[2],
                           self.swirl_sign or 1.0, near)
