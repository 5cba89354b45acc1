"""``apf``: the paper's follower law (Algorithm 1, eqs. 18–21) as a plug-in, the default.

The field and its refinements are :mod:`swarm.model.apf`'s; this is the law the
run has always had, through the contract: attraction to ``obs.slot`` (the slot
behind its reference, eq. 18), repulsion from the map's cells within ε0 and from
``obs.neighbours`` within ε0 (eqs. 19–20), line-of-sight guidance round walls, the
swirl that keeps it off local minima, and, within the stop tolerance, the turn
onto its reference's heading. Its commands are :class:`FollowerController`'s bit
for bit: it asks for the robots within ε0 (``obs.near_poses``, at most the sensing
radius), in the clock's order, so the repulsion adds the same terms in the same
order (a property test holds it).

Parameters: any key of the ``[apf]`` table (``k_att``, ``eps0_robot_m``, ...) over
the run's ``[apf]`` values.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from operator import attrgetter
from typing import Any, overload

import numpy as np

from swarm.model.apf import ApfParams, apf_command, choose_swirl_sign
from swarm.model.apf_batch import apf_commands
from swarm.model.guidance import LineOfSightGuide
from swarm.model.laws.contract import (
    Command,
    LawContext,
    LawError,
    Observation,
    ObservationBatch,
    check_params,
)

#: ``[apf]`` table key -> :class:`ApfParams` field (the others are spelt alike).
CONFIG_KEYS = {"eps0_obstacle_m": "eps0_obstacle", "eps0_robot_m": "eps0_robot",
               "stop_tolerance_m": "stop_tolerance"}
_CHOICES = {"speed_alignment": ("cosine", "none"), "guidance": ("line_of_sight", "none")}


def apf_params(base: ApfParams, params: Mapping[str, Any]) -> ApfParams:
    """``base`` (the run's ``[apf]``) with the law's ``params`` (``[apf]`` keys) on top."""
    fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
    known = {key: fields[CONFIG_KEYS.get(key, key)]
             for key in (*(k for k in fields if k not in CONFIG_KEYS.values()), *CONFIG_KEYS)}
    merged = check_params("apf", params, known)
    for key, value in merged.items():
        if key in _CHOICES and value not in _CHOICES[key]:
            raise LawError(f"apf: parameter {key!r} must be one of {_CHOICES[key]} "
                           f"(got {value!r})")
        if isinstance(value, float) and not (math.isfinite(value) and value >= 0.0):
            raise LawError(f"apf: parameter {key!r} must be finite and >= 0 (got {value!r})")
    return ApfParams(**{CONFIG_KEYS.get(k, k): v for k, v in merged.items()})


class ApfLaw:
    """Algorithm 1 for one follower, given what it observes this tick."""

    def __init__(self, *, robot_id: str, params: Mapping[str, Any],
                 context: LawContext) -> None:
        self.robot_id = robot_id
        self.params = apf_params(context.apf, params) if params else context.apf
        self.obstacles = context.obstacle_index
        self.swirl_sign: float | None = None  # kept while any obstacle is within ε0
        self.guide: LineOfSightGuide | None = None
        if self.params.guidance == "line_of_sight" and len(self.obstacles):
            from swarm.model.controllers import map_indexes

            self.guide = LineOfSightGuide(map_indexes(context.map)[1], self.obstacles,
                                          context.robot_radius_m)

    def command(self, obs: Observation) -> Command:
        """The (v, ω) of this tick (Algorithm 1)."""
        me, p = obs.me, self.params
        others = obs.near_poses(p.eps0_robot)  # beyond ε0 no term: a superset will do
        slot = obs.slot
        if self.guide is not None and math.hypot(slot[0] - me[0], slot[1] - me[1]) > \
                p.stop_tolerance:
            slot = self.guide.target((me[0], me[1]), slot)
        near = self.obstacles.near(me[0], me[1], p.eps0_obstacle)  # once a tick
        lean = choose_swirl_sign(me, slot, self.obstacles, p, near)
        if lean is None:
            self.swirl_sign = None
        elif self.swirl_sign is None:
            self.swirl_sign = lean
        return apf_command(me, slot, self.obstacles, others, p, obs.reference[2],
                           self.swirl_sign or 1.0, near)

    @classmethod
    def command_batch(cls, laws: Sequence[ApfLaw], batch: ObservationBatch
                      ) -> tuple[np.ndarray, np.ndarray]:
        """Every row's :meth:`command` at once (:func:`swarm.model.apf_batch.apf_commands`);
        rows whose laws have other parameters are stepped apart, each group at once."""
        n = len(batch)
        params = list(map(_PARAMS, laws))
        maps = list(map(_OBSTACLES, laws))
        if n and params.count(params[0]) == n and maps.count(maps[0]) == n:  # (identity
            return cls._group(laws, batch)  # first: the run's [apf] for every follower)
        v, w = np.zeros(n), np.zeros(n)
        groups: dict[tuple[int, int], list[int]] = {}  # (rows of one params and map)
        for k, law in enumerate(laws):
            groups.setdefault((id(law.params), id(law.obstacles)), []).append(k)
        for rows in groups.values():
            v[rows], w[rows] = cls._group([laws[k] for k in rows], batch.take(rows))
        return v, w

    @staticmethod
    def _group(laws: Sequence[ApfLaw], batch: ObservationBatch
               ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`command_batch` of laws of one parameter set and map."""
        p = laws[0].params
        pair_rows, pair_xyt = batch.near(p.eps0_robot)
        swirl = list(map(_SWIRL, laws))
        v, w, changed = apf_commands(batch.me, batch.slot, batch.reference[:, 2], pair_rows,
                                     pair_xyt, p, laws[0].obstacles, _Guides(laws), swirl)
        for k in changed:
            laws[k].swirl_sign = swirl[k]
        return v, w

    def state(self) -> dict[str, Any]:
        """What it carries from tick to tick (the optional snapshot hook)."""
        return {"swirl_sign": self.swirl_sign}

    def restore(self, state: Mapping[str, Any]) -> None:
        """Take up :meth:`state`'s value again."""
        sign = state.get("swirl_sign")
        self.swirl_sign = None if sign is None else float(sign)


_PARAMS, _OBSTACLES, _SWIRL = (attrgetter(a) for a in ("params", "obstacles", "swirl_sign"))


class _Guides(Sequence[LineOfSightGuide | None]):
    """Each law's guide, looked up when the kernel asks (it asks of few rows)."""

    def __init__(self, laws: Sequence[ApfLaw]) -> None:
        self.laws = laws

    @overload
    def __getitem__(self, k: int) -> LineOfSightGuide | None: ...
    @overload
    def __getitem__(self, k: slice) -> Sequence[LineOfSightGuide | None]: ...

    def __getitem__(self, k: int | slice) -> Any:
        if isinstance(k, slice):
            return [law.guide for law in self.laws[k]]
        return self.laws[k].guide

    def __len__(self) -> int:
        return len(self.laws)
