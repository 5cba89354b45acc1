"""A run forked from a snapshot of another: ``swarm up --from FILE --at T``.

The fork reads the last snapshot of the log at or before T (:mod:`swarm.logs.snapshots`),
restores world's lockstep and every controller from it (:meth:`Lockstep.restored`,
:meth:`ObservingController.restore`) and runs on from that tick through the same
lockstep as every run (:func:`swarm.model.lockstep.run_lockstep`): in this process,
or as a distributed run whose every process starts from its own part of the snapshot
(the launcher writes one file per process, ``RUN_DIR/restore/<process>.msgpack``).

With nothing changed, the fork's messages from the snapshot's tick on are the
parent's, byte for byte, faults and noise included. Its log starts at that tick
with the snapshot itself, after the parent's ``path/leader`` (copied, so that the
log reads alone); it holds no ``event/start`` (the run started in its parent).

Which controllers a fork has: one per robot whose controller put a snapshot at that
tick (a robot whose controller was gone then stays parked, as it was), and one per
scheduled join still to come. A follower that joined the parent by hand is driven by
a follower of the fork's own, on its slot.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from swarm.logs.snapshots import RunSnapshot
from swarm.model.controllers import plan_for
from swarm.model.kinematics import Pose
from swarm.model.lockstep import Lockstep, run_lockstep
from swarm.model.runtime import ObservingController, follower_observer, leader_observer
from swarm.model.scenario import Scenario
from swarm.model.snapshot import SnapshotError
from swarm.model.world import World
from swarm.runner.inprocess import DirectIO, RunOutcome, Sink


@dataclass(frozen=True)
class ForkSpec:
    """What a fork is: the parent's log (``file``), its run id and the snapshot's tick,
    and the changes made (``--set`` and ``--law`` as given, in order)."""

    file: str
    parent_run: str
    tick: int
    changes: tuple[str, ...] = ()

    def parent(self) -> dict[str, Any]:
        """``result.json``'s ``parent``."""
        return {"run_id": self.parent_run, "file": self.file, "tick": self.tick}


def leader_path(snap: RunSnapshot, sc: Scenario) -> list[tuple[float, float]]:
    """The A* path the fork's leader follows: its snapshot's, else the log's, else a
    new plan."""
    policy = snap.controllers.get("leader", {}).get("policy")
    if isinstance(policy, Mapping) and isinstance(policy.get("waypoints"), (list, tuple)):
        try:
            return [(float(p[0]), float(p[1])) for p in policy["waypoints"]]
        except (TypeError, ValueError, IndexError):
            pass  # the restore names what is wrong with it
    return list(snap.path) if snap.path else plan_for(sc)


def poses_of(snap: RunSnapshot) -> Callable[[int], Mapping[str, Pose]]:
    """The poses of a clock the snapshot names, as the in-process run hands them."""
    def get(tick: int) -> Mapping[str, Pose]:
        return dict(snap.clocks[tick].items())
    return get


def restore_controllers(sc: Scenario, seed: int, lockstep: Lockstep, snap: RunSnapshot,
                        path: list[tuple[float, float]]) -> list[ObservingController]:
    """The fork's controllers (module docstring), each restored from its snapshot."""
    world = lockstep.world
    out: list[ObservingController] = []
    if "leader" in snap.controllers:
        out.append(leader_observer(sc, path, seed))
    for robot in sc.follower_ids + sc.scheduled_join_ids:
        if robot in snap.controllers or robot not in world.poses:
            out.append(follower_observer(sc, robot, seed))
    known = {c.robot for c in out}
    for robot in snap.controllers:
        if robot not in known:  # joined the parent by hand: its slot is world's
            if robot not in world.slots:
                raise SnapshotError(f"state/{robot}", "a controller of no robot of world's")
            out.append(follower_observer(sc, robot, seed, slot=world.slots[robot]))
    get = poses_of(snap)
    for c in out:
        state = snap.controllers.get(c.robot)
        if state is not None:
            c.restore(state, get)
    return out


def fork_in_process(sc: Scenario, seed: int, snap: RunSnapshot,
                    progress: Callable[[World], None] | None = None,
                    sink: Sink | None = None, per_tick: bool = False,
                    keep_trajectory: bool = False) -> RunOutcome:
    """Run ``sc`` in this process from the snapshot ``snap`` on (a
    :class:`SnapshotError` if it cannot be restored into ``sc``); its outcome."""
    wall0 = time.perf_counter()
    lockstep = Lockstep.restored(sc, seed, snap.world)
    path = leader_path(snap, sc)
    controllers = restore_controllers(sc, seed, lockstep, snap, path)
    if sink is not None and snap.path_payload is not None:
        sink("path/leader", 0.0, snap.path_payload)  # the log reads alone
    io = DirectIO(lockstep, controllers, path, sink, progress, keep_trajectory, per_tick)
    ending = run_lockstep(lockstep, io)
    w = lockstep.world
    return RunOutcome(ending.completed, w.tick, w.time, time.perf_counter() - wall0, w, path,
                      io.trajectory, io.events, ending.reason, io.done)
