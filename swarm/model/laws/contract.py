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
have; and ``command_batch(laws, batch)`` on the law's class (:class:`BatchLaw`): every
robot of the class at once, row k of an :class:`ObservationBatch` for ``laws[k]``,
each row bit for bit its ``command`` (the in-process run steps its followers so;
docs/laws.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from itertools import chain
from typing import Any, NamedTuple, Protocol, cast, runtime_checkable

import numpy as np

from swarm.model.apf import ApfParams
from swarm.model.kinematics import Pose
from swarm.model.neighbours import box_pairs, neighbours_within, repellers
from swarm.model.obstacles import NearPoint, ObstacleIndex
from swarm.model.posetable import PoseTable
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


class PoseView:
    """The poses a row saw (a mapping id -> pose) as arrays, made once per mapping a tick:
    ``ids`` in its order, ``xyt`` (N × 3: x m, y m, θ rad, the mapping's floats) and
    ``index`` (id -> its row of ``xyt``)."""

    __slots__ = ("ids", "index", "poses", "xyt")

    def __init__(self, poses: Mapping[str, Pose], xyt: np.ndarray | None = None,
                 index: Mapping[str, int] | None = None) -> None:
        self.poses = poses
        self.ids = list(poses)
        n = len(self.ids)
        # a decoded clock holds its floats in a row already: a pool's view of a
        # 1,000-robot clock was 1,000 tuples made and iterated a tick, most of its step
        flat = poses.flat if type(poses) is PoseTable else chain.from_iterable(poses.values())
        self.xyt = xyt if xyt is not None else np.fromiter(flat, np.float64, 3 * n).reshape(n, 3)
        self.index = index if index is not None else {r: k for k, r in enumerate(self.ids)}


class ObservationBatch:
    """What the followers of one law see at one tick, a row each (structure of arrays):
    row k is :meth:`row` (k), the :class:`Observation` ``robot_ids[k]``'s law would be
    handed alone, field for field and bit for bit.

    ``tick``, ``t`` (s), ``dt`` (s) as in :class:`Observation` (one tick for every row);
    per row: ``robot_ids``, ``obs_tick`` (int64), ``me`` (n × 3), ``reference_ids``,
    ``reference`` (n × 3), ``slot`` (n × 2), ``d``, ``phi`` (n), ``limits`` (n × 2:
    v_max, ω_max), ``formation`` (a mapping each), ``sensing_radius_m`` (n). The arrays
    are read-only. :meth:`near` and :meth:`neighbours` are the rows' ``near_poses`` and
    ``neighbours``, every row at once.

    ``views``: the poses each row was made from (rows that saw the same poses share
    one mapping, and its :class:`PoseView` in ``pose_views`` if the caller has it);
    ``at``: each row's robot's place in its view's order.
    """

    def __init__(self, tick: int, t: float, dt: float, robot_ids: Sequence[str],
                 obs_tick: np.ndarray, me: np.ndarray, reference_ids: Sequence[str],
                 reference: np.ndarray, slot: np.ndarray, d: np.ndarray, phi: np.ndarray,
                 limits: np.ndarray, formation: Sequence[Mapping[str, Slot]],
                 sensing_radius_m: np.ndarray, views: Sequence[Mapping[str, Pose]],
                 at: np.ndarray, obstacles: ObstacleIndex,
                 pose_views: Mapping[int, PoseView] | None = None) -> None:
        self.tick, self.t, self.dt = tick, t, dt
        self.robot_ids, self.reference_ids = tuple(robot_ids), tuple(reference_ids)
        self.formation = tuple(formation)
        self.obs_tick, self.me, self.reference, self.slot = obs_tick, me, reference, slot
        self.d, self.phi, self.limits, self.sensing_radius_m = d, phi, limits, sensing_radius_m
        for a in (obs_tick, me, reference, slot, d, phi, limits, sensing_radius_m):
            a.setflags(write=False)
        self._views, self._at, self._obstacles = tuple(views), at, obstacles
        self._pose_views: dict[int, PoseView] = dict(pose_views or {})

    @classmethod
    def of(cls, observations: Sequence[Observation]) -> ObservationBatch:
        """The batch whose rows are ``observations`` (of one tick, one map)."""
        obs = observations
        views = [o._seen() for o in obs]
        at = np.array([_place(v, o.robot_id) for v, o in zip(views, obs, strict=True)],
                      dtype=np.int64)
        first = obs[0] if obs else Observation(0, 0.0, 0.0, 0, "", (0.0, 0.0, 0.0), "",
                                               (0.0, 0.0, 0.0), (0.0, 0.0), 0.0, 0.0,
                                               (0.0, 0.0), {}, 0.0, {}, ObstacleIndex([]))
        return cls(first.tick, first.t, first.dt, [o.robot_id for o in obs],
                   np.array([o.obs_tick for o in obs], dtype=np.int64),
                   _rows([o.me for o in obs], 3), [o.reference_id for o in obs],
                   _rows([o.reference for o in obs], 3), _rows([o.slot for o in obs], 2),
                   np.array([o.d for o in obs], dtype=np.float64),
                   np.array([o.phi for o in obs], dtype=np.float64),
                   _rows([o.limits for o in obs], 2), [o.formation for o in obs],
                   np.array([o.sensing_radius_m for o in obs], dtype=np.float64), views, at,
                   cast(ObstacleIndex, tuple.__getitem__(first, _POSES + 1)))

    def __len__(self) -> int:
        return len(self.robot_ids)

    def row(self, k: int) -> Observation:
        """Row ``k`` as the :class:`Observation` its law would be handed alone."""
        lim = self.limits[k].tolist()
        return Observation(self.tick, self.t, self.dt, int(self.obs_tick[k]),
                           self.robot_ids[k], _pose(self.me[k]), self.reference_ids[k],
                           _pose(self.reference[k]), (float(self.slot[k, 0]),
                                                      float(self.slot[k, 1])),
                           float(self.d[k]), float(self.phi[k]), (lim[0], lim[1]),
                           self.formation[k], float(self.sensing_radius_m[k]),
                           self._views[k], self._obstacles)

    def take(self, rows: Sequence[int]) -> ObservationBatch:
        """The batch of ``rows`` of this one, in that order."""
        k = np.asarray(rows, dtype=np.int64)
        return ObservationBatch(
            self.tick, self.t, self.dt, [self.robot_ids[j] for j in rows], self.obs_tick[k],
            self.me[k], [self.reference_ids[j] for j in rows], self.reference[k],
            self.slot[k], self.d[k], self.phi[k], self.limits[k],
            [self.formation[j] for j in rows], self.sensing_radius_m[k],
            [self._views[j] for j in rows], self._at[k], self._obstacles, self._pose_views)

    def near(self, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Every row's :meth:`Observation.near_poses` (``radius_m``) at once: (rows (m,
        int64), poses (m × 3)), grouped by row in row order, each row's in the clock's
        order: every other robot within ``radius_m`` of the row's robot, **and perhaps
        some beyond** (the law ignores those beyond ``radius_m``)."""
        rows, _ids, poses = self._pairs(radius_m, exact=False)
        return rows, poses

    def neighbours(self) -> tuple[np.ndarray, list[str], np.ndarray]:
        """Every row's :attr:`Observation.neighbours` at once: (rows, their ids, poses
        (m × 3)), grouped by row in row order, each row's in the clock's order."""
        return self._pairs(math.inf, exact=True)

    def _pairs(self, radius_m: float, exact: bool
               ) -> tuple[np.ndarray, list[str], np.ndarray]:
        """The robots round each row within ``radius_m`` and perhaps more (at most its
        sensing radius), or (``exact``) its neighbours, with their ids (else none)."""
        rows_parts: list[np.ndarray] = []
        pose_parts: list[np.ndarray] = []
        ids: list[str] = []
        for rows in self._by_view().values():
            within = radius_m <= self.sensing_radius_m[rows]
            boxed = [] if exact else np.asarray(rows)[within].tolist()
            if len(boxed) > 1:  # one grid for the rows that saw these poses
                pv = self._pose_view(self._views[rows[0]])
                at = self._at[boxed]
                if (at < 0).any():  # where the caller did not say: look it up
                    at = np.array([pv.index[self.robot_ids[k]] for k in boxed])
                # the pairs of these rows' robots only (a pool's 64 of a 1,000-robot clock)
                me, other = box_pairs(pv.xyt, radius_m, at)
                row_of = np.full(len(pv.ids), -1, dtype=np.int64)
                row_of[at] = boxed
                mine = row_of[me]
                keep = mine >= 0
                rows_parts.append(mine[keep])
                pose_parts.append(pv.xyt[other[keep]])
                rows = np.asarray(rows)[~within].tolist()
            for k in rows:  # alone on its poses (noise, latency), or beyond its radius
                obs = self.row(k)
                found = list(obs.neighbours.items()) if exact else \
                    [("", p) for p in obs.near_poses(radius_m)]
                rows_parts.append(np.full(len(found), k, dtype=np.int64))
                pose_parts.append(_rows([p for _, p in found], 3))
                ids += [r for r, _ in found]
        if not rows_parts:
            return np.empty(0, dtype=np.int64), [], np.empty((0, 3))
        rows_all = np.concatenate(rows_parts)
        order = np.argsort(rows_all, kind="stable")
        return rows_all[order], [ids[j] for j in order.tolist()] if exact else [], \
            np.concatenate(pose_parts)[order]

    def _by_view(self) -> dict[int, list[int]]:
        views = self._views
        if views and views.count(views[0]) == len(views):  # (identity first: a C loop)
            return {id(views[0]): list(range(len(views)))}
        groups: dict[int, list[int]] = {}
        for k, view in enumerate(self._views):
            groups.setdefault(id(view), []).append(k)
        return groups

    def _pose_view(self, view: Mapping[str, Pose]) -> PoseView:
        pv = self._pose_views.get(id(view))
        if pv is None or pv.poses is not view:
            pv = self._pose_views[id(view)] = PoseView(view)
        return pv


def _place(view: Mapping[str, Pose], robot: str) -> int:
    for k, r in enumerate(view):
        if r == robot:
            return k
    return -1


def _pose(row: np.ndarray) -> Pose:
    x, y, theta = row.tolist()
    return (x, y, theta)


def _rows(values: Sequence[Sequence[float]], width: int) -> np.ndarray:
    return np.array(values, dtype=np.float64).reshape(len(values), width)


@runtime_checkable
class Law(Protocol):
    """A follower law: ``command(obs)`` -> (v m/s, ω rad/s), two finite floats."""

    def command(self, obs: Observation) -> Command:
        """The command of this tick."""
        ...


class BatchLaw(Law, Protocol):
    """A law whose class also steps many of its robots at once (optional, docs/laws.md).

    ``command_batch(laws, batch)``, a classmethod: ``laws[k]`` (of this class) is the law
    of ``batch``'s row k; it returns (v m/s, ω rad/s) as two float64 arrays of
    ``len(batch)``, row k's command bit for bit what ``laws[k].command(batch.row(k))``
    returns, with the same effect on ``laws[k]``'s state, whatever the other rows."""

    @classmethod
    def command_batch(cls, laws: Sequence[Law], batch: ObservationBatch
                      ) -> tuple[np.ndarray, np.ndarray]: ...


def batch_method(law: object) -> Callable[[Sequence[Law], ObservationBatch],
                                          tuple[np.ndarray, np.ndarray]] | None:
    """The ``command_batch`` of ``law``'s class, if it offers one."""
    method = getattr(type(law), "command_batch", None)
    return method if callable(method) else None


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
