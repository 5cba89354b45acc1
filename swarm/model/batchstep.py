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
from swarm.model.controllers import Command
from swarm.model.kinematics import Pose
from swarm.model.laws.contract import ObservationBatch, PoseView, batch_method
from swarm.model.laws.driver import LawDriver, act_batch
from swarm.model.runtime import ObservingController
from swarm.model.scenario import Slot

#: (robot, its command, what the network did and its law's fault, for the log)
Step = tuple[str, Command, dict[str, Any]]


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


@dataclass
class _Plan:
    """How the controllers of the robots in the world step: made again when the
    world's robots change or a batch law falls at fault."""

    ids: list[str]
    index: dict[str, int]
    present: list[ObservingController]
    alone: list[int]
    groups: list[_Group]


class BatchStepper:
    """The controllers of one process, stepped a tick at a time (module docstring)."""

    def __init__(self, controllers: Sequence[ObservingController], batch: bool = True) -> None:
        """``batch``: False steps every controller alone (the reference, for tests and
        benchmarks)."""
        self.controllers = list(controllers)
        self.batch = batch
        self._plan: _Plan | None = None

    def step(self, tick: int, t: float, poses: Mapping[str, Pose]) -> list[Step]:
        """Every command of tick ``tick`` (sim time ``t``) from world's ``poses``, in the
        controllers' order, for the robots in ``poses``."""
        plan = self._plan
        if plan is None or len(plan.ids) != len(poses) or plan.ids != list(poses):
            plan = self._plan = self._make_plan(poses)
        out: list[Step | None] = [None] * len(plan.present)
        for k in plan.alone:
            c = plan.present[k]
            command, info = c.step(tick, t, poses)
            out[k] = (c.robot, command, info)
        view = PoseView(poses, index=plan.index)
        for group in plan.groups:
            _step_group(group, plan, tick, t, view, out)
            if any(d.fault is not None for d in group.drivers):
                self._plan = None  # its faulted laws step alone from the next tick
        return [s for s in out if s is not None]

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
        return _Plan(ids, index, present, alone,
                     [_Group.of(*m, index) for m in members.values()])


def _step_group(group: _Group, plan: _Plan, tick: int, t: float, view: PoseView,
                out: list[Step | None]) -> None:
    """Sense, observe and command every member of ``group``; into ``out``."""
    base: dict[str, Any] = {"obs_tick": tick}  # what a direct member's link did
    for m in group.held:
        out[group.places[m]] = (group.robot_ids[m], (0.0, 0.0), base)
    members = group.direct.tolist()
    infos = [base] * len(members)
    seen: list[tuple[int, Mapping[str, Pose], Pose, Pose]] = []
    for m in group.sensed:
        c = plan.present[group.places[m]]
        obs_tick, poses, info = c.sense(tick, t, view.poses)
        ref = None if poses is None else poses.get(group.reference_ids[m])
        if poses is None or ref is None:
            out[group.places[m]] = (c.robot, (0.0, 0.0), info)
            continue
        members.append(m)
        infos.append(info)
        seen.append((obs_tick, poses, poses[c.robot], ref))
    if not members:
        return
    drivers = [group.drivers[m] for m in members]
    v, w = act_batch(drivers, _batch(group, members, seen, tick, t, view))
    for m, driver, vk, wk, info in zip(members, drivers, v, w, infos, strict=True):
        if driver.fault is not None:
            info = {**info, "law_fault": driver.fault}
        out[group.places[m]] = (group.robot_ids[m], (vk, wk), info)


def _batch(group: _Group, members: list[int], seen: list[tuple[int, Mapping[str, Pose],
                                                               Pose, Pose]],
           tick: int, t: float, view: PoseView) -> ObservationBatch:
    """The batch of ``members``: the direct ones first (rows from ``view``, the tick's
    poses as arrays), then those with ``seen`` (obs tick, poses, own pose, reference's)."""
    n_direct = len(group.direct)
    me, ref = view.xyt[group.at], view.xyt[group.ref_at]
    obs_tick = np.full(len(members), tick, dtype=np.int64)
    at = np.append(group.at, np.full(len(seen), -1, dtype=np.int64))
    views: list[Mapping[str, Pose]] = [view.poses] * n_direct
    if seen:
        me = np.vstack((me, np.array([s[2] for s in seen], dtype=np.float64)))
        ref = np.vstack((ref, np.array([s[3] for s in seen], dtype=np.float64)))
        obs_tick[n_direct:] = [s[0] for s in seen]
        views += [s[1] for s in seen]
    k = np.array(members, dtype=np.int64)
    d, phi = group.d[k], group.phi[k]
    return ObservationBatch(
        tick, t, group.drivers[0].context.dt_s, [group.robot_ids[m] for m in members],
        obs_tick, me, [group.reference_ids[m] for m in members], ref,
        formation_slots(ref, d, phi), d, phi, group.limits[k],
        [group.formation[m] for m in members], group.sensing[k], views, at,
        group.drivers[0].obstacles, {id(view.poses): view})


def formation_slots(ref: np.ndarray, d: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """:func:`swarm.model.formation.formation_slot` of each row: p_ref − d [cos(θ_ref −
    φ), sin(θ_ref − φ)] (n × 2, m)."""
    angle = ref[:, 2] - phi
    return np.stack((ref[:, 0] - d * vm.cos(angle), ref[:, 1] - d * vm.sin(angle)), axis=1)
