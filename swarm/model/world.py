"""The world's truth: every robot's pose, the step, collisions, completion.

The distributed world node and the in-process reference run both drive this
class, so they integrate, detect collisions and decide "done" identically.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from itertools import chain
from typing import Any

import numpy as np

from swarm.model import vecmath as vm
from swarm.model.contact_list import ClearanceList, ContactList
from swarm.model.formation import formation_slot, leader_errors, robot_errors
from swarm.model.kinematics import Pose, step_unicycle, step_unicycles, wrap_angle
from swarm.model.noise import DiffDrive, NoiseSpec, actuate
from swarm.model.obstacles import ObstacleIndex
from swarm.model.scenario import Scenario, Slot
from swarm.model.snapshot import Fields, SnapshotError, array, number, pose, string
from swarm.model.tables import CommandDict, PoseDict, pose_arrays

#: From how many robots world steps them all at once (numpy): below, its fixed cost
#: is more than a loop's (the results are the same either way).
VECTOR_FROM_ROBOTS = 40


@dataclass
class World:
    """Every robot's true pose at tick ``tick``, and what the run has seen so far.

    ``dt`` (s) is the time step, ``radius`` (m) every robot's radius; the leader
    has arrived within ``goal_tol_m``/``goal_tol_rad`` of ``goal``, a follower
    is settled within ``follower_tol_m`` of its slot (and, unless
    ``align_tol_rad`` is None, within it of the leader's heading).
    ``leader_limits``/``follower_limits``: (v_max m/s, ω_max rad/s) that every
    applied command is clamped to, as a robot's drive would; then ``noise`` (its
    actuator part, drawn with ``seed``) and the differential ``drive``'s wheel limits
    act on it.
    ``min_separation`` (m, centre to centre) and ``min_clearance`` (m, robot
    edge to cell) are the run's minima so far; ``contact_list`` and ``clearance_list``
    find the pairs and robots the contact check measures (kept from tick to tick;
    what they find is what measuring everything finds).
    """

    dt: float
    radius: float
    obstacles: ObstacleIndex
    goal: Pose
    goal_tol_m: float
    goal_tol_rad: float
    follower_tol_m: float
    align_tol_rad: float | None
    poses: dict[str, Pose]
    slots: dict[str, Slot]
    tick: int = 0
    collisions: list[dict[str, Any]] = field(default_factory=list)
    noise: NoiseSpec | None = None
    drive: DiffDrive | None = None
    seed: int = 0
    leader_limits: tuple[float, float] = (math.inf, math.inf)
    follower_limits: tuple[float, float] = (math.inf, math.inf)
    min_separation: float = math.inf
    min_clearance: float = math.inf
    _in_contact: set[tuple[str, str]] = field(default_factory=set)
    # caches of the contact check, one per world (not arguments: a copy gets its own)
    contact_list: ContactList = field(default_factory=ContactList, init=False, repr=False,
                                      compare=False)
    clearance_list: ClearanceList = field(default_factory=ClearanceList, init=False,
                                          repr=False, compare=False)
    _errors_plan: tuple[Any, ...] | None = field(default=None, init=False, repr=False,
                                                 compare=False)

    @classmethod
    def from_scenario(cls, sc: Scenario) -> World:
        """The world at tick 0: the leader and the config's followers at their starts."""
        poses: dict[str, Pose] = PoseDict(leader=sc.leader_start)
        slots: dict[str, Slot] = {}
        for f in sc.followers:
            poses[f.id] = f.start
            slots[f.id] = f.slot
        return cls(sc.dt_s, sc.map.robot_radius_m, ObstacleIndex(sc.map.obstacles),
                   sc.leader_goal, sc.gains.goal_tolerance_m, sc.gains.goal_tolerance_rad,
                   sc.apf.stop_tolerance,
                   sc.apf.align_tolerance_rad if sc.apf.align_heading else None,
                   poses, slots, noise=sc.noise if sc.noise.actuates else None,
                   drive=sc.drive, leader_limits=(sc.gains.v_max, sc.gains.omega_max),
                   follower_limits=(sc.apf.v_max, sc.apf.omega_max))

    @property
    def time(self) -> float:
        """Simulated time of the current tick (s)."""
        return self.tick * self.dt

    def snapshot(self) -> dict[str, Any]:
        """The truth at this tick and what the run has seen so far (the contact check's
        lists are left out: they change no result, and are made again)."""
        return {"tick": self.tick,
                "poses": [[r, *p] for r, p in self.poses.items()],
                "slots": [[r, s.d, s.phi, s.reference] for r, s in self.slots.items()],
                "collisions": [dict(c) for c in self.collisions],
                "in_contact": [list(pair) for pair in sorted(self._in_contact)],
                "min_separation_m": self.min_separation,
                "min_clearance_m": self.min_clearance}

    def restore(self, state: Fields) -> None:
        """Take up :meth:`snapshot`'s state again (this world's map, limits and noise)."""
        self.tick = state.integer("tick")
        self.poses = PoseDict((r, pose(row, state.place("poses", i), 1))
                              for i, (r, row) in enumerate(state.rows("poses", 4)))
        self.slots = {}
        for i, (r, row) in enumerate(state.rows("slots", 4)):
            at = state.place("slots", i)
            self.slots[r] = Slot(number(row[1], f"{at}[1]"), number(row[2], f"{at}[2]"),
                                 string(row[3], f"{at}[3]"))
        self.collisions = []
        for i, c in enumerate(state.seq("collisions")):
            f = Fields(c, state.place("collisions", i))
            self.collisions.append({"tick": f.integer("tick"), "time_s": f.number("time_s"),
                                    "a": f.text("a"), "b": f.text("b")})
        self._in_contact = set()
        for i, pair in enumerate(state.seq("in_contact")):
            at = state.place("in_contact", i)
            a, b = array(pair, at, 2)
            self._in_contact.add((string(a, f"{at}[0]"), string(b, f"{at}[1]")))
        self.min_separation = state.number("min_separation_m", infinite=True)
        self.min_clearance = state.number("min_clearance_m", infinite=True)
        if "leader" not in self.poses:
            raise SnapshotError(f"{state.at}.poses", "no leader among them")
        self.contact_list = ContactList()
        self.clearance_list = ClearanceList()

    def add_robot(self, robot_id: str, pose: Pose, slot: Slot | None) -> None:
        """Put a robot into the world at ``pose`` (a follower with its ``slot``)."""
        self.poses[robot_id] = pose
        if slot is not None:
            self.slots[robot_id] = slot
        self._errors_plan = None

    def check_collisions(self) -> list[dict[str, Any]]:
        """Record new contacts at the current tick; returns the new ones."""
        pairs, min_sep = self.contact_list.contacts(self.poses, self.radius,
                                                     self.min_separation)
        self.min_separation = min(self.min_separation, min_sep)
        contact = set(pairs)
        for rid, gap in self.clearance_list.gaps(self.poses, self.obstacles, self.radius,
                                                 self.min_clearance).items():
            self.min_clearance = min(self.min_clearance, gap)
            if gap < 0:
                contact.add((rid, "obstacle"))
        new: list[dict[str, Any]] = []
        for pair in sorted(contact - self._in_contact):
            event = {"tick": self.tick, "time_s": self.time, "a": pair[0], "b": pair[1]}
            self.collisions.append(event)
            new.append(event)
        self._in_contact = contact
        return new

    def leader_arrived(self) -> bool:
        """The leader is on its goal pose within the goal tolerances."""
        dist, dth = leader_errors(self.poses["leader"], self.goal)
        return dist <= self.goal_tol_m and dth <= self.goal_tol_rad

    def distance_to_target(self, robot_id: str) -> float:
        """The leader's distance to its goal, a follower's to its formation slot (behind
        its reference; inf while its reference is not in the world)."""
        x, y, _ = self.poses[robot_id]
        if robot_id == "leader":
            return math.hypot(self.goal[0] - x, self.goal[1] - y)
        s = self.slots[robot_id]
        ref = self.poses.get(s.reference)
        if ref is None:
            return math.inf
        sx, sy = formation_slot(ref, s.d, s.phi)
        return math.hypot(sx - x, sy - y)

    def follower_settled(self, robot_id: str) -> bool:
        """Within δ of its slot (and, when aligning, on its reference's heading)."""
        if self.distance_to_target(robot_id) > self.follower_tol_m:
            return False
        if self.align_tol_rad is None:
            return True
        err = wrap_angle(self.poses[self.slots[robot_id].reference][2] -
                         self.poses[robot_id][2])
        return abs(err) <= self.align_tol_rad

    def done(self, active: set[str] | None = None) -> bool:
        """Leader on its goal pose and every (active) follower settled in its slot."""
        if not self.leader_arrived():
            return False
        return all(self.follower_settled(r)
                   for r in self.slots if active is None or r in active)

    def limits(self, robot: str) -> tuple[float, float]:
        """(v_max m/s, ω_max rad/s) of ``robot``'s drive."""
        return self.leader_limits if robot == "leader" else self.follower_limits

    def step(self, commands: Mapping[str, tuple[float, float]]
             ) -> Mapping[str, tuple[float, float]]:
        """Integrate eq. (1) over dt, each command clamped to its robot's limits; a
        robot with no command holds still. Returns what was applied (m/s, rad/s).

        Above :data:`VECTOR_FROM_ROBOTS` robots every robot at once, by the same
        operations (:meth:`_step_all`), else robot by robot: the same poses either way."""
        if len(commands) > VECTOR_FROM_ROBOTS:
            return self._step_all(commands)
        applied: dict[str, tuple[float, float]] = {}
        for rid, (v, w) in commands.items():
            if rid in self.poses:
                # limits(rid), inline (1,000 robots a tick)
                v_max, w_max = self.leader_limits if rid == "leader" else self.follower_limits
                # max(-v_max, min(v_max, v)) spelt out, NaN and -0.0 alike: no calls
                v = v if v < v_max else v_max
                v = v if v > -v_max else -v_max
                w = w if w < w_max else w_max
                w = w if w > -w_max else -w_max
                if self.noise is not None and (v or w):  # (0, 0): held still, motors off
                    v, w = actuate(rid, self.tick, v, w, self.seed, self.noise)
                if self.drive is not None:
                    v, w = self.drive.limit(v, w)
                self.poses[rid] = step_unicycle(self.poses[rid], v, w, self.dt)
                applied[rid] = (v, w)
        self.tick += 1
        return applied

    def _step_all(self, commands: Mapping[str, tuple[float, float]]
                  ) -> Mapping[str, tuple[float, float]]:
        """:meth:`step` of every robot at once (numpy, :mod:`swarm.model.vecmath`)."""
        all_ids, all_xyt = pose_arrays(self.poses)
        given = commands.arrays_for(all_ids) if isinstance(commands, CommandDict) else None
        if given is not None:  # every robot's, in world's order (the in-process run's)
            ids, (v, w) = all_ids, given
        else:
            ids = [r for r in commands if r in self.poses]
            if ids == all_ids:  # every robot's, in world's order (the world node's): the
                ids = all_ids   # ids world keeps, which the metrics' last step measured
            vw = np.fromiter(chain.from_iterable(commands[r] for r in ids), np.float64,
                             2 * len(ids))
            v, w = vw[0::2], vw[1::2]
        n = len(ids)
        lead = np.zeros(n, dtype=bool)
        if "leader" in commands and "leader" in self.poses:
            lead[ids.index("leader")] = True  # (first, in world's order)
        v_max = np.where(lead, self.leader_limits[0], self.follower_limits[0])
        w_max = np.where(lead, self.leader_limits[1], self.follower_limits[1])
        v = np.where(v < v_max, v, v_max)  # the loop's clamp, NaN and -0.0 alike
        v = np.where(v > -v_max, v, -v_max)
        w = np.where(w < w_max, w, w_max)
        w = np.where(w > -w_max, w, -w_max)
        if self.noise is not None:  # (0, 0): held still, motors off
            for k in np.flatnonzero((v != 0.0) | (w != 0.0)).tolist():
                v[k], w[k] = actuate(ids[k], self.tick, float(v[k]), float(w[k]), self.seed,
                                     self.noise)
        if self.drive is not None:
            v, w = self.drive.limit_each(v, w)
        xyt = all_xyt if ids is all_ids else np.fromiter(  # (equal ids are world's: above)
            chain.from_iterable(self.poses[r] for r in ids), np.float64, 3 * n).reshape(n, 3)
        x, y, theta = step_unicycles(xyt[:, 0], xyt[:, 1], xyt[:, 2], v, w, self.dt)
        new = np.stack((x, y, theta), axis=1)
        if isinstance(self.poses, PoseDict):
            self.poses.set_all(ids, new)
        else:
            self.poses.update(zip(ids, map(tuple, new.tolist()), strict=True))
        self.tick += 1
        return CommandDict(ids, v, w)

    def errors(self) -> dict[str, tuple[float, float]]:
        """The paper's (distance m, angle rad) error of every robot with a target now."""
        if len(self.poses) > VECTOR_FROM_ROBOTS:
            ids, e_d, e_a, _ = self.error_arrays()
            return dict(zip(ids, zip(e_d.tolist(), e_a.tolist(), strict=True), strict=True))
        slots = {r: (s.d, s.phi) for r, s in self.slots.items()}
        return robot_errors(self.goal, self.poses, slots,
                            {r: s.reference for r, s in self.slots.items()})

    def error_arrays(self) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`errors` as (the robots, their distance errors m, angle errors rad, their
        positions: n × 2, m), the leader first, the followers in world's order: every
        follower at once (numpy, :func:`swarm.model.formation.follower_errors`'
        operations)."""
        ids, xyt = pose_arrays(self.poses)
        plan = self._errors_plan
        if plan is None or plan[0] != ids or plan[1] != len(self.slots):
            plan = self._errors_plan = (list(ids), len(self.slots), *self._error_rows(ids))
        _, _, robots, rows, refs, d, phi = plan
        me, ref = xyt[rows], xyt[refs]
        dx, dy = ref[:, 0] - me[:, 0], ref[:, 1] - me[:, 1]
        e_d = np.abs(vm.hypot(dx, dy) - d)
        e_a = np.abs(vm.wrap_angle(ref[:, 2] - vm.atan2(dy, dx) - phi))
        lead = leader_errors(self.poses["leader"], self.goal)
        xy = np.vstack((self.poses["leader"][:2], me[:, :2]))
        return robots, np.append(lead[0], e_d), np.append(lead[1], e_a), xy

    def _error_rows(self, ids: list[str]) -> tuple[list[str], np.ndarray, np.ndarray,
                                                   np.ndarray, np.ndarray]:
        """The followers with an error (a slot, their reference in the world), their rows
        and their references' rows of the pose arrays, and their slots' d and φ."""
        index = {r: k for k, r in enumerate(ids)}
        found = [(r, index[r], index[s.reference], s.d, s.phi)
                 for r in ids if r != "leader" and (s := self.slots.get(r)) is not None
                 and s.reference in index]
        return (["leader", *(f[0] for f in found)],
                np.array([f[1] for f in found], dtype=np.int64),
                np.array([f[2] for f in found], dtype=np.int64),
                np.array([f[3] for f in found], dtype=np.float64),
                np.array([f[4] for f in found], dtype=np.float64))
