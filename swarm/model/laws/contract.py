"""The follower-law contract: what a law is given, what it returns (docs/laws.md).

A law is built once per follower, by a factory called with keyword arguments
``robot_id`` (str), ``params`` (its own parameter table, read-only) and, if its
signature takes it, ``context`` (:class:`LawContext`: what the robot knows before
the run starts). Every tick it is handed an :class:`Observation` and returns
``(v, ω)`` (m/s, rad/s) as two finite floats.

What a law sees is what a process on the bus sees: the poses that arrived over
its faulty link, with the run's pose noise on them; its command then goes back
over the link and the wheel limits act on it. The framework builds the
observation; what it costs beyond that (``neighbours``, ``obstacles``) is
computed only if the law reads it.

Optional hooks: ``state() -> dict`` and ``restore(state)``, the law's memory as
plain values: a run's snapshots carry it and a fork of the run hands it back
(:class:`~swarm.model.laws.driver.LawDriver`'s ``snapshot``/``restore``,
docs/replay.md), so a law with memory forked from a snapshot goes on as it would
have; and a batch method stepping many robots of one law at once (a vectorised
kernel; nothing calls it yet).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any, NamedTuple, Protocol, cast, runtime_checkable

from swarm.model.apf import ApfParams
from swarm.model.kinematics import Pose
from swarm.model.neighbours import neighbours_within, repellers
from swarm.model.obstacles import NearPoint, ObstacleIndex
from swarm.model.scenario import MapSpec, Slot

#: (v m/s, ω rad/s)
Command = tuple[float, float]


#: Where the poses an observation was made from sit in its tuple (the map's index next).
_POSES = 14


class LawError(Exception):
    """A law cannot be had: an unknown name, an import that fails, params it refuses,
    or a factory that does not give a law. The message is one line."""


@dataclass(frozen=True)
class LawContext:
    """What a follower's law knows before the run starts.

    ``robot_id``; ``dt_s`` the tick (s); ``robot_radius_m`` every robot's radius;
    ``map`` the map (bounds and occupied 1 m cells); ``slot`` its slot (d m, φ rad,
    reference id); ``formation`` every follower's slot by id (the config's and the
    scheduled joins'); ``sensing_radius_m`` how far it sees other robots;
    ``limits`` (v_max m/s, ω_max rad/s) its drive clamps commands to;
    ``stop_tolerance_m`` and ``align_tolerance_rad`` (None: no heading needed) the
    run's rule for a settled follower (within that of its slot, on its reference's
    heading); ``apf`` the run's ``[apf]`` table (the apf law's parameters, whose
    repulsion the other built-ins reuse).
    """

    robot_id: str
    dt_s: float
    robot_radius_m: float
    map: MapSpec
    slot: Slot
    formation: Mapping[str, Slot]
    sensing_radius_m: float
    limits: tuple[float, float]
    stop_tolerance_m: float
    align_tolerance_rad: float | None
    apf: ApfParams

    @property
    def obstacle_index(self) -> ObstacleIndex:
        """The map's cells, indexed for look-ups near a point (shared, built once)."""
        from swarm.model.controllers import map_indexes

        return map_indexes(self.map)[0]


class _Fields(NamedTuple):
    tick: int
    t: float
    dt: float
    obs_tick: int
    robot_id: str
    me: Pose
    reference_id: str
    reference: Pose
    slot: tuple[float, float]
    d: float
    phi: float
    limits: tuple[float, float]
    formation: Mapping[str, Slot]
    sensing_radius_m: float


class Observation(_Fields):
    """What a follower's law sees at one tick (read-only).

    ``tick``, ``t`` (s), ``dt`` (s): the tick its command is for; ``obs_tick`` the tick
    of the poses it sees (older than ``tick`` under latency); ``robot_id``;
    ``me`` its pose (x m, y m, θ rad); ``reference_id`` and ``reference`` the robot it
    keeps formation on and its pose; ``d`` (m), ``phi`` (rad) its slot and ``slot``
    where that is this tick, p_ref − d [cos(θ_ref − φ), sin(θ_ref − φ)];
    ``limits`` (v_max, ω_max); ``formation`` every follower's slot by id;
    ``neighbours`` (id -> pose, the others within ``sensing_radius_m``, in the
    clock's order) and ``obstacles`` (the cells within it: nearest point x, y and
    distance, m) are computed when first read.

    A tuple underneath (built every tick, for every follower: a tuple is the cheapest
    object to make); the poses it was made from and the map's index follow the named
    fields, for :attr:`neighbours` and :attr:`obstacles`.
    """

    def __new__(cls, tick: int, t: float, dt: float, obs_tick: int, robot_id: str,
                me: Pose, reference_id: str, reference: Pose, slot: tuple[float, float],
                d: float, phi: float, limits: tuple[float, float],
                formation: Mapping[str, Slot], sensing_radius_m: float,
                poses: Mapping[str, Pose], obstacles: ObstacleIndex) -> Observation:
        return tuple.__new__(cls, (tick, t, dt, obs_tick, robot_id, me, reference_id,
                                   reference, slot, d, phi, limits, formation,
                                   sensing_radius_m, poses, obstacles))

    def __repr__(self) -> str:
        """The named fields (namedtuple's own repr fails on the hidden items)."""
        named = ", ".join(f"{name}={value!r}" for name, value in
                          zip(self._fields, tuple.__iter__(self), strict=False))
        return f"Observation({named})"

    @cached_property
    def neighbours(self) -> dict[str, Pose]:
        """The other robots whose centre is within ``sensing_radius_m``, id -> pose."""
        me = self.me
        return neighbours_within(self._seen(), self.robot_id, me[0], me[1],
                                 self.sensing_radius_m)

    def _seen(self) -> Mapping[str, Pose]:
        """The poses it was made from (the hidden item after the named fields)."""
        return cast("Mapping[str, Pose]", tuple.__getitem__(self, _POSES))

    def near_poses(self, radius_m: float) -> list[Pose]:
        """The poses of the other robots that may be within ``radius_m`` of it, in the
        clock's order: every one within it, **and perhaps some beyond** (whichever look
        costs least), so the law must ignore those beyond ``radius_m`` itself, as a
        force with a cut-off distance does. Cheaper than :attr:`neighbours` for such a
        law (the apf law's repulsion); beyond ``sensing_radius_m`` it is
        :attr:`neighbours`' poses."""
        if radius_m > self.sensing_radius_m:
            return list(self.neighbours.values())
        me = self.me
        return repellers(self._seen(), self.robot_id, me[0], me[1], radius_m)

    @cached_property
    def obstacles(self) -> list[NearPoint]:
        """The map's cells within ``sensing_radius_m``: (x m, y m) of each one's nearest
        point and its distance (m)."""
        me = self.me
        index = cast(ObstacleIndex, tuple.__getitem__(self, _POSES + 1))
        return index.near(me[0], me[1], self.sensing_radius_m)


@runtime_checkable
class Law(Protocol):
    """A follower law: ``command(obs)`` -> (v m/s, ω rad/s), two finite floats."""

    def command(self, obs: Observation) -> Command:
        """The command of this tick."""
        ...


class LawFactory(Protocol):
    """A class or function that builds a law (``context`` only if it takes it)."""

    def __call__(self, *, robot_id: str, params: Mapping[str, Any],
                 context: LawContext) -> Law: ...


def check_params(law: str, params: Mapping[str, Any], known: Mapping[str, Any]
                 ) -> dict[str, Any]:
    """``known`` (name -> default) with ``params`` on top; a :class:`LawError` for a
    name it does not know or a value not of its default's type (ints pass as floats)."""
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise LawError(f"{law}: unknown parameter {unknown[0]!r} (known: "
                       f"{', '.join(sorted(known))})")
    out = dict(known)
    for name, value in params.items():
        default = known[name]
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            ok = type(value) is type(default)
        else:
            ok = type(value) in (int, float)
            value = float(value) if ok else value
        if not ok:
            raise LawError(f"{law}: parameter {name!r} must be a {type(default).__name__} "
                           f"(got {value!r})")
        out[name] = value
    return out
