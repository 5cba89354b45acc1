"""One tick of the lockstep, shared by the world node and the in-process run.

Holds world's truth (:class:`World`), world's side of the command links
(:class:`WorldInput`), the robots that are parked (their controller is gone:
they hold still and stay obstacles for the others), the joins scheduled in the
config, and the rule for when a run is over.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from swarm.config import Config
from swarm.model.kinematics import Pose
from swarm.model.runtime import Command, WorldInput
from swarm.model.world import Slot, World


@dataclass
class Ending:
    completed: bool
    reason: str


@dataclass
class Lockstep:
    cfg: Config
    seed: int
    world: World = field(init=False)
    input: WorldInput = field(init=False)
    parked: set[str] = field(default_factory=set)
    leader_lost_at: float | None = None
    hold_open_s: float = 0.0
    notes: dict[str, dict] = field(default_factory=dict)
    _pending: list[tuple[str, Pose, Slot]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.world = World.from_config(self.cfg)
        self.input = WorldInput(self.cfg, list(self.world.poses), self.seed)
        self.max_ticks = round(self.cfg.sim.max_time_s / self.cfg.sim.dt)
        self.schedule: dict[int, list] = {}
        for e in self.cfg.events:
            self.schedule.setdefault(self.cfg.join_tick(e), []).append(e.join)

    @property
    def tick(self) -> int:
        return self.world.tick

    def begin_tick(self) -> list[tuple[str, dict]]:
        """Robots joining now, then new collisions: the events of this tick."""
        events: list[tuple[str, dict]] = []
        joins = [(j.id, tuple(j.start), Slot(j.d, j.phi))
                 for j in self.schedule.pop(self.tick, [])]
        for robot, pose, slot in joins + self._pending:
            self.world.add_robot(robot, pose, slot)  # type: ignore[arg-type]
            self.input.add(robot)
            self.parked.discard(robot)
            events.append(("join", {"robot": robot, "pose": list(pose), "d": slot.d,
                                    "phi": slot.phi}))
        self._pending.clear()
        for c in self.world.check_collisions():
            events.append(("collision", c))
        return events

    def spawn_refusal(self, robot: str, pose: Pose) -> str | None:
        """Why a robot may not be spawned at ``pose`` now (None: it may)."""
        w = self.world
        if robot in w.poses or any(p[0] == robot for p in self._pending):
            return f"a robot named {robot!r} is already in the run"
        if not all(math.isfinite(v) for v in pose):
            return "the start pose must be finite"
        xmin, ymin, xmax, ymax = self.cfg.bounds
        if not (xmin <= pose[0] <= xmax and ymin <= pose[1] <= ymax):
            return f"start ({pose[0]:g}, {pose[1]:g}) is outside the map {self.cfg.bounds}"
        gap = w.obstacles.distance(pose[0], pose[1]) - w.radius
        if gap < 0:
            return f"start ({pose[0]:g}, {pose[1]:g}) is inside an obstacle"
        for other, p in w.poses.items():
            if math.hypot(p[0] - pose[0], p[1] - pose[1]) < 2 * w.radius:
                return f"start ({pose[0]:g}, {pose[1]:g}) collides with {other}"
        return None

    def spawn(self, robot: str, pose: Pose, d: float, phi: float) -> None:
        """Add a robot at the start of the next tick (check :meth:`spawn_refusal` first)."""
        self._pending.append((robot, pose, Slot(d, phi)))

    def park(self, robot: str) -> bool:
        """The robot's controller is gone: hold it still. True if it was moving."""
        if robot not in self.world.poses or robot in self.parked:
            return False
        self.parked.add(robot)
        if robot == "leader" and self.leader_lost_at is None:
            self.leader_lost_at = self.world.time
        return True

    def unpark(self, robot: str) -> None:
        self.parked.discard(robot)

    def ending(self) -> Ending | None:
        """Whether the run is over at this tick, and how."""
        w = self.world
        active = {r for r in w.slots if r not in self.parked}
        if w.time < self.hold_open_s:
            return None
        if self.leader_lost_at is not None:
            if all(w.follower_settled(r) for r in active):
                return Ending(False, f"leader lost at t = {self.leader_lost_at:.2f} s; "
                                     "followers holding their slots")
            return self._timeout()
        if w.done(active):
            if self.parked:
                return Ending(False, "converged, but parked: " + ", ".join(sorted(self.parked)))
            return Ending(True, "converged")
        return self._timeout()

    def done_payload(self, ending: Ending) -> dict:
        """What ``event/done`` says of the run (the launcher builds result.json from it)."""
        w = self.world
        return {"completed": ending.completed, "reason": ending.reason, "ticks": w.tick,
                "sim_time_s": w.time, "poses": {r: list(p) for r, p in w.poses.items()},
                "slots": {r: [s.d, s.phi] for r, s in w.slots.items()},
                "parked": sorted(self.parked), "collisions": w.collisions,
                "min_separation_m": w.min_separation,
                "min_obstacle_clearance_m": w.min_clearance}

    def _timeout(self) -> Ending | None:
        if self.tick >= self.max_ticks:
            return Ending(False, f"not converged after {self.cfg.sim.max_time_s:g} s")
        return None

    def step(self, received: Mapping[str, Command]) -> list[tuple[str, dict]]:
        """Apply the commands that reached world and integrate to the next tick."""
        commands, self.notes, stale = self.input.apply(self.tick, self.world.time, received,
                                                       self.parked)
        self.world.step(commands)
        return [("stale", e) for e in stale]
