"""What a run is, as the model sees it: map, robots, gains, faults, time.

The config layer builds a :class:`Scenario` from a TOML file; the model never
sees the file, its schema or its parser. Every length is in metres, every angle
in radians, every time in seconds of simulated time.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType
from typing import Any

from swarm.model.apf import ApfParams
from swarm.model.faults import FaultPlan
from swarm.model.gotopose import GoToPoseGains
from swarm.model.kinematics import Pose
from swarm.model.noise import DiffDrive, NoiseSpec

Point = tuple[float, float]

#: A robot id: what a config, a join and the bus accept (it is a key-expression chunk).
ROBOT_ID_PATTERN = r"^[A-Za-z0-9_]{1,64}$"
#: Most robots in one run, the leader and every follower (joins too): what the bus's
#: messages may list (``swarm.bus.messages.MAX_ROBOTS``), 10× the design point.
MAX_ROBOTS = 10_000
#: Names a follower may not take: the run's other processes and identities, and the
#: ``followers`` group of the fault links.
RESERVED_IDS = ("leader", "followers", "world", "planner", "recorder", "viewer", "launcher",
                "router")


@dataclass(frozen=True)
class MapSpec:
    """The 1 m occupancy grid of the paper, and the robots' size on it.

    ``obstacles``: occupied cell centres (m, on half-integers); ``bounds``:
    (xmin, ymin, xmax, ymax) of the map (m); ``robot_radius_m``: every robot's
    radius; ``inflation_m``: the planner's clearance from occupied cells;
    ``connectivity``: 4 or 8 neighbours for A*.
    """

    obstacles: tuple[Point, ...]
    bounds: tuple[float, float, float, float]
    robot_radius_m: float
    inflation_m: float
    connectivity: int = 8

    def contains(self, x: float, y: float) -> bool:
        """Whether (x, y) (m) lies inside the map's bounds."""
        xmin, ymin, xmax, ymax = self.bounds
        return xmin <= x <= xmax and ymin <= y <= ymax


#: The robot a follower keeps formation on unless its config says otherwise.
LEADER = "leader"


@dataclass(frozen=True)
class Slot:
    """A follower's formation slot: distance ``d`` (m) and angle ``phi`` (rad) behind
    its ``reference``, the robot it keeps formation on (the leader, or another follower:
    a chain)."""

    d: float
    phi: float
    reference: str = LEADER


def _frozen(params: Mapping[str, Any]) -> Mapping[str, Any]:
    return MappingProxyType(dict(params))


@dataclass(frozen=True)
class LawSpec:
    """A follower law by name (a built-in, an entry point of ``swarm.laws`` or
    ``"module:attr"``, :mod:`swarm.model.laws.registry`) and its own parameter table
    (read-only)."""

    name: str = "apf"
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", _frozen(self.params))


@dataclass(frozen=True)
class FollowerSpec:
    """A follower: its id, start pose (x m, y m, θ rad), formation slot and law."""

    id: str
    start: Pose
    slot: Slot
    law: LawSpec = field(default_factory=LawSpec)


@dataclass(frozen=True)
class ScheduledJoin:
    """A follower that enters the run at tick ``tick`` (sim time tick · dt)."""

    tick: int
    follower: FollowerSpec


@dataclass(frozen=True)
class Scenario:
    """One run: map, leader (start, goal, eq. 4/12/15 gains), followers
    (Algorithm 1 parameters, each its law), scheduled joins, network faults, time step ``dt_s``,
    the time limit ``max_time_s`` (s of simulated time), and the band (m, rad) within
    which a robot counts as settled (:mod:`swarm.model.metrics`), the robots' sensing
    and actuation noise and their differential drive (:mod:`swarm.model.noise`)."""

    dt_s: float
    max_time_s: float
    map: MapSpec
    leader_start: Pose
    leader_goal: Pose
    gains: GoToPoseGains
    apf: ApfParams
    followers: tuple[FollowerSpec, ...] = ()
    joins: tuple[ScheduledJoin, ...] = ()
    faults: FaultPlan = field(default_factory=FaultPlan)
    settle_band_m: float = 0.05
    settle_band_rad: float = 0.05
    noise: NoiseSpec = field(default_factory=NoiseSpec)
    drive: DiffDrive | None = None
    #: the law of a follower that joins by hand (``[laws] default`` and its params)
    default_law: LawSpec = field(default_factory=LawSpec)
    #: what a law sees of the others: the robots within this distance (m, centres)
    sensing_radius_m: float = 3.0
    #: a law call that takes longer (s of wall time) is a fault (``sim.tick_deadline_s``)
    tick_deadline_s: float = 5.0
    #: the run's own metrics (:mod:`swarm.model.metric_plugins`), by name
    metric_plugins: tuple[str, ...] = ()
    #: a snapshot of the run's state every this many ticks (0: none), at the ticks
    #: that are multiples of it (:mod:`swarm.model.snapshot`, ``[log] snapshot_every_s``)
    snapshot_every_ticks: int = 0

    @property
    def follower_ids(self) -> list[str]:
        """The followers of the config, in order."""
        return [f.id for f in self.followers]

    @property
    def scheduled_join_ids(self) -> list[str]:
        """The followers that join by a scheduled event, in order."""
        return [j.follower.id for j in self.joins]

    @property
    def max_ticks(self) -> int:
        """The tick at which a run that has not converged ends."""
        return round(self.max_time_s / self.dt_s)

    def slot_of(self, robot: str) -> Slot | None:
        """The slot of a follower of the config or of a scheduled join (None: neither)."""
        return self._slots.get(robot)

    def slot_map(self, joins: bool = True) -> dict[str, tuple[float, float]]:
        """Every follower's (d m, φ rad): the config's, and the scheduled joiners' if
        ``joins``."""
        slots = self._slots if joins else {f.id: f.slot for f in self.followers}
        return {robot: (slot.d, slot.phi) for robot, slot in slots.items()}

    @property
    def formation(self) -> Mapping[str, Slot]:
        """Every follower's and scheduled joiner's slot, by id (read-only)."""
        return MappingProxyType(self._slots)

    def law_of(self, robot: str) -> LawSpec:
        """The law of a follower of the config or of a scheduled join, else the default
        (a follower that joins by hand)."""
        spec = self._specs.get(robot)
        return self.default_law if spec is None else spec.law

    def reference_map(self) -> dict[str, str]:
        """Every follower's and scheduled joiner's reference, by id."""
        return {robot: slot.reference for robot, slot in self._slots.items()}

    @cached_property
    def _specs(self) -> dict[str, FollowerSpec]:
        return {f.id: f for f in (*self.followers, *(j.follower for j in self.joins))}

    @cached_property
    def _slots(self) -> dict[str, Slot]:
        """The slot of every follower and scheduled joiner, by id (ids are unique)."""
        return {f.id: f.slot for f in (*self.followers, *(j.follower for j in self.joins))}
