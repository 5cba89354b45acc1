"""Every controller of a process stepped for one tick: a batch law's followers at once.

The in-process run holds every controller of the run. Called robot by robot, the
followers' laws were about 60 % of a 1,000-follower tick (the issue's profile).
Here the followers whose law's class offers ``command_batch`` (docs/laws.md) are
stepped a class at a time: their observations of the tick as arrays
(:class:`~swarm.model.laws.contract.ObservationBatch`), one call, the commands
checked by :func:`~swarm.model.laws.driver.act_batch`. Every other controller (the
leader, a law without a batch method, a law at fault) steps as it does alone
(:meth:`ObservingController.step`). What each robot sees and commands is what it
would alone, bit for bit (the batch method's contract; a property test and the
whole-run tests hold the apf law to it), so a distributed run, whose followers each
step alone, stays equal to the in-process one.

A follower whose ``world-><robot>`` link is perfect and whose sensors have no noise
sees the tick's poses at once, as they are (its link's fast path,
:meth:`~swarm.model.faults.NewestValue.send_and_update`, would hand them over
unchanged; a perfect link's next delivery does not depend on the ones before, so
the link is not called and its counters do not move): its row is taken from the
tick's pose array, with no call per robot. Any other follower goes through its link
and sensors one by one (:meth:`ObservingController.sense`), as alone.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarm.model import vecmath as vm
from swarm.model.kinematics import Pose
from swarm.model.laws.contract import Law, ObservationBatch, PoseView, batch_method
from swarm.model.laws.driver import LawDriver, act_batch
from swarm.model.runtime import ObservingController
from swarm.model.scenario import Slot
from swarm.model.tables import Command, CommandDict, pose_arrays


@dataclass
class _Group:
    """The followers of one batch law class in the world: where they are among the
    controllers and what of their rows does not change from tick to tick."""

    places: list[int]
    drivers: list[LawDriver]
    #: members that see the poses at once, and where they and their references are
    direct: np.ndarray
    at: np.ndarray
    ref_at: np.ndarray
    #: members that go through their link and sensors, and those holding still (a
    #: direct member whose reference is not in the world yet)
    sensed: list[int]
    held: list[int]
    #: per member: d, φ, limits, sensing radius (arrays), ids, references, formations
    d: np.ndarray
    phi: np.ndarray
    limits: np.ndarray
    sensing: np.ndarray
    robot_ids: list[str]
    reference_ids: list[str]
    formation: list[Mapping[str, Slot]]
    #: the batch's fixed parts when every member is direct (the common case), made once
    fixed: _Fixed | None = None

    @classmethod
    def of(cls, places: list[int], drivers: list[LawDriver], direct: list[bool],
           index: Mapping[str, int]) -> _Group:
        ctx = [d.context for d in drivers]
        ref_at = [index.get(d.reference, -1) for d in drivers]
        fast = [m for m, ok in enumerate(direct) if ok and ref_at[m] >= 0]
        return cls(places, drivers, np.array(fast, dtype=np.int64),
                   np.array([index[ctx[m].robot_id] for m in fast], dtype=np.int64),
                   np.array([ref_at[m] for m in fast], dtype=np.int64),
                   [m for m, ok in enumerate(direct) if not ok],
                   [m for m, ok in enumerate(direct) if ok and ref_at[m] < 0],
                   np.array([d.d for d in drivers], dtype=np.float64),
                   np.array([d.phi for d in drivers], dtype=np.float64),
                   np.array([c.limits for c in ctx], dtype=np.float64).reshape(-1, 2),
                   np.array([c.sensing_radius_m for c in ctx], dtype=np.float64),
                   [c.robot_id for c in ctx], [d.reference for d in drivers],
                   [c.formation for c in ctx])

    def fixed_of(self, members: list[int]) -> _Fixed:
        """The parts of a batch of ``members`` that do not change from tick to tick (kept
        for the direct members)."""
        if self.fixed is not None and self.fixed.members == members:
            return self.fixed
        k = np.array(members, dtype=np.int64)
        drivers = [self.drivers[m] for m in members]
        fixed = _Fixed(members, drivers, [d.law for d in drivers],
                       tuple(self.robot_ids[m] for m in members),
                       tuple(self.reference_ids[m] for m in members),
                       tuple(self.formation[m] for m in members), self.d[k], self.phi[k],
                       self.limits[k], self.sensing[k], np.array(self.places)[k])
        if members == self.direct.tolist():
            self.fixed = fixed
        return fixed


@dataclass
class _Fixed:
    members: list[int]
    drivers: list[LawDriver]
    laws: list[Law]
    robot_ids: tuple[str, ...]
    reference_ids: tuple[str, ...]
    formation: tuple[Mapping[str, Slot], ...]
    d: np.ndarray
    phi: np.ndarray
    limits: np.ndarray
    sensing: np.ndarray
    places: np.ndarray  # among the controllers


@dataclass
class _Plan:
    """How the controllers of the robots in the world step: made again when the
    world's robots change or a batch law falls at fault."""

    ids: list[str]
    index: dict[str, int]
    present: list[ObservingController]
    alone: list[int]
    groups: list[_Group]

    @property
    def robots(self) -> list[str]:
        return [c.robot for c in self.present]


@dataclass
class Steps:
    """The commands of one tick, in the controllers' order: ``robots``, ``commands``
    (by robot, v m/s, ω rad/s, with their arrays), ``infos`` (what the network did, a
    law's fault: for the log; the members of a batch that saw the poses at once share
    one), ``faults`` (robot -> its law's fault, for those at fault)."""

    robots: list[str]
    commands: Mapping[str, Command]
    infos: list[dict[str, Any]]
    faults: dict[str, dict[str, str]]


#: From how many followers of one law class a batch pays (its fixed cost is numpy's
#: cost per call; measured: bench_batch in docs/benchmarks.md). Below, alone.
BATCH_FROM_FOLLOWERS = 40


class BatchStepper:
    """The controllers of one process, stepped a tick at a time (module docstring)."""

    def __init__(self, controllers: Sequence[ObservingController], batch: bool = True) -> None:
        """``batch``: False steps every controller alone (the reference, for tests and
        benchmarks)."""
        self.controllers = list(controllers)
        self.batch = batch
        self._plan: _Plan | None = None
        self._robots: list[str] = []

    def step(self, tick: int, t: float, poses: Mapping[str, Pose],
             truth: Mapping[str, Pose] | None = None) -> Steps:
        """Every command of tick ``tick`` (sim time ``t``) from world's ``poses`` (a copy
        of ``truth``, world's own, whose arrays a batch takes if given), in the
        controllers' order, for the robots in ``poses``."""
        plan = self._plan
        if plan is None or len(plan.ids) != len(poses) or plan.ids != list(poses):
            plan = self._plan = self._make_plan(poses)
            self._robots = plan.robots
        if not plan.groups:  # every controller alone: no array made
            return self._step_alone(plan, tick, t, poses)
        n = len(plan.present)
        v, w = np.zeros(n), np.zeros(n)
        base: dict[str, Any] = {"obs_tick": tick}  # what a direct member's link did
        infos: list[dict[str, Any]] = [base] * n
        faults: dict[str, dict[str, str]] = {}
        for k in plan.alone:
            c = plan.present[k]
            (v[k], w[k]), infos[k] = c.step(tick, t, poses)
            if "law_fault" in infos[k]:
                faults[c.robot] = infos[k]["law_fault"]
        view = PoseView(poses, pose_arrays(poses if truth is None else truth)[1], plan.index)
        for group in plan.groups:
            if _step_group(group, plan, tick, t, view, (v, w, infos, faults)):
                self._plan = None  # its faulted laws step alone from the next tick
        return Steps(self._robots, CommandDict(self._robots, v, w), infos, faults)

    def _step_alone(self, plan: _Plan, tick: int, t: float, poses: Mapping[str, Pose]
                    ) -> Steps:
        commands: dict[str, Command] = {}
        infos: list[dict[str, Any]] = []
        faults: dict[str, dict[str, str]] = {}
        for c in plan.present:
            commands[c.robot], info = c.step(tick, t, poses)
            infos.append(info)
            if "law_fault" in info:
                faults[c.robot] = info["law_fault"]
        return Steps(self._robots, commands, infos, faults)

    def _make_plan(self, poses: Mapping[str, Pose]) -> _Plan:
        ids = list(poses)
        index = {r: k for k, r in enumerate(ids)}
        present = [c for c in self.controllers if c.robot in index]
        alone: list[int] = []
        members: dict[type, tuple[list[int], list[LawDriver], list[bool]]] = {}
        for k, c in enumerate(present):
            law = c.law
            if not self.batch or law is None or law.fault is not None or \
                    batch_method(law.law) is None:
                alone.append(k)
                continue
            places, drivers, direct = members.setdefault(type(law.law), ([], [], []))
            places.append(k)
            drivers.append(law)
            direct.append(c.noise is None and c.inbox.link.perfect)
        groups = []
        for places, drivers, direct in members.values():
            if len(places) >= BATCH_FROM_FOLLOWERS:
                groups.append(_Group.of(places, drivers, direct, index))
            else:  # too few for a batch to pay: alone
                alone += places
        return _Plan(ids, index, present, sorted(alone), groups)


_Out = tuple[np.ndarray, np.ndarray, list[dict[str, Any]], dict[str, dict[str, str]]]


def _step_group(group: _Group, plan: _Plan, tick: int, t: float, view: PoseView,
                out: _Out) -> bool:
    """Sense, observe and command every member of ``group``, into ``out`` (v, ω, infos,
    faults by controller): a member that holds still keeps its (0, 0). Whether a law
    of it fell at fault."""
    v, w, infos, faults = out
    members = group.direct.tolist()
    seen: list[tuple[int, Mapping[str, Pose], Pose, Pose]] = []
    for m in group.sensed:
        k = group.places[m]
        obs_tick, poses, info = plan.present[k].sense(tick, t, view.poses)
        infos[k] = info
        ref = None if poses is None else poses.get(group.reference_ids[m])
        if poses is not None and ref is not None:
            members.append(m)
            seen.append((obs_tick, poses, poses[group.robot_ids[m]], ref))
    if not members:
        return False
    fixed = group.fixed_of(members)
    gv, gw, fell = act_batch(fixed.drivers, _batch(group, fixed, seen, tick, t, view),
                             fixed.laws)
    v[fixed.places], w[fixed.places] = gv, gw
    if fell:
        for k, robot, driver in zip(fixed.places.tolist(), fixed.robot_ids, fixed.drivers,
                                    strict=True):
            if driver.fault is not None:
                infos[k] = {**infos[k], "law_fault": driver.fault}
                faults[robot] = driver.fault
    return fell


def _batch(group: _Group, fixed: _Fixed, seen: list[tuple[int, Mapping[str, Pose], Pose,
                                                         Pose]],
           tick: int, t: float, view: PoseView) -> ObservationBatch:
    """The batch of ``fixed.members``: the direct ones first (rows from ``view``, the
    tick's poses as arrays), then those with ``seen`` (obs tick, poses, own pose,
    reference's)."""
    n_direct = len(group.direct)
    me, ref = view.xyt[group.at], view.xyt[group.ref_at]
    obs_tick = np.full(len(fixed.members), tick, dtype=np.int64)
    at = np.append(group.at, np.full(len(seen), -1, dtype=np.int64))
    views: list[Mapping[str, Pose]] = [view.poses] * n_direct
    if seen:
        me = np.vstack((me, np.array([s[2] for s in seen], dtype=np.float64)))
        ref = np.vstack((ref, np.array([s[3] for s in seen], dtype=np.float64)))
        obs_tick[n_direct:] = [s[0] for s in seen]
        views += [s[1] for s in seen]
    return ObservationBatch(
        tick, t, group.drivers[0].context.dt_s, fixed.robot_ids, obs_tick, me,
        fixed.reference_ids, ref, formation_slots(ref, fixed.d, fixed.phi), fixed.d,
        fixed.phi, fixed.limits, fixed.formation, fixed.sensing, views, at,
        group.drivers[0].obstacles, {id(view.poses): view})


def formation_slots(ref: np.ndarray, d: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """:func:`swarm.model.formation.formation_slot` of each row: p_ref − d [cos(θ_ref −
    φ), sin(θ_ref − φ)] (n × 2, m)."""
    angle = ref[:, 2] - phi
    return np.stack((ref[:, 0] - d * vm.cos(angle), ref[:, 1] - d * vm.sin(angle)), axis=1)
