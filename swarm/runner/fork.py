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
scheduled join still to come. A fork of a parent with a follower that joined by hand
(``swarm join``) whose joiner was there at that tick (it put a snapshot), or one driven
by a controller of someone else's (``--external``, which puts no snapshot), is
refused: neither is a robot the fork can restore. A robot added by hand and parked
then (its joiner gone, or given up on) stays parked in the fork, under world's rules
for it (the snapshot's ``joiners``): ``swarm join --id`` may drive it again there
unless it was given up on, and its stalls stay counted.
"""

from __future__ import annotations

import struct
import time
import tomllib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from swarm.bus.codec import restore_msg
from swarm.config import (
    Config,
    ConfigError,
    parse_assignment,
    parse_config,
    snapshot_ticks,
    to_scenario,
    with_fault_overrides,
    with_law,
    with_overrides,
)
from swarm.files import write_file_atomic
from swarm.logs.reader import RunLog, check_log_file
from swarm.logs.snapshots import RunSnapshot, SnapshotRefused, read_snapshot, referenced_ticks
from swarm.model.controllers import plan_for
from swarm.model.kinematics import Pose
from swarm.model.lockstep import Lockstep, run_lockstep
from swarm.model.runtime import ObservingController, follower_observer, leader_observer
from swarm.model.scenario import Scenario
from swarm.model.snapshot import SnapshotError
from swarm.model.world import World
from swarm.runner.inprocess import DirectIO, RunOutcome, Sink
from swarm.runner.outputs import ForkSpec
from swarm.runner.supervisor import Fork

#: The flags of ``swarm up`` a fork takes as changes: (flag, keyword of
#: :func:`swarm.config.with_fault_overrides`).
FAULT_FLAGS = (("--latency", "latency"), ("--jitter", "jitter"), ("--dropout", "dropout"),
               ("--seed", "seed"), ("--preset", "preset"), ("--pose-noise", "pose_noise"))


def plan_fork(file: str, at_s: float, law: str | None = None, assigns: Sequence[str] = (),
              flags: Mapping[str, Any] | None = None) -> tuple[Config, ForkSpec]:
    """The config of a fork of the log ``file`` at its snapshot at or before ``at_s``
    (sim s), with ``--law`` ``law``, the ``--set`` ``assigns`` and the fault flags
    ``flags`` (keyword of :data:`FAULT_FLAGS` -> value, None: not given) applied, and
    what it is a fork of; a :class:`ConfigError` of one line if it cannot be one."""
    if not at_s >= 0 or at_s != at_s or at_s == float("inf"):
        raise ConfigError(f"--at: must be a time >= 0 s (got {at_s})")
    parent = _parent_config(file)
    changes: list[str] = []
    given = {k: v for k, v in (flags or {}).items() if v is not None}
    cfg = with_fault_overrides(parent, **given)
    changes += [f"{flag} {given[key]}" for flag, key in FAULT_FLAGS if key in given]
    cfg = with_law(cfg, law)
    changes += [] if law is None else [f"--law {law}"]
    cfg = with_overrides(cfg, dict(parse_assignment(a) for a in assigns))
    changes += [f"--set {a}" for a in assigns]
    if cfg.sim.dt != parent.sim.dt or snapshot_ticks(cfg) != snapshot_ticks(parent):
        raise ConfigError("--set: a fork keeps its parent's sim.dt and log.snapshot_every_s "
                          "(its ticks and snapshots are its parent's)")
    try:
        snap = read_snapshot(Path(file), at_s, history=bool(cfg.metrics.plugins))
    except SnapshotRefused as exc:
        raise ConfigError(f"{file}: {exc}") from None
    except (OSError, ValueError, EOFError, struct.error, KeyError) as exc:
        raise ConfigError(f"{file}: cannot be read as an MCAP log ({exc}); if its writer was "
                          "killed, swarm log recover rewrites it") from None
    spec = ForkSpec(file, snap.run, snap.tick, tuple(changes), snap)
    check_fork(cfg, spec)
    return cfg, spec


def _parent_config(file: str) -> Config:
    """The effective config of the log ``file`` (its metadata), laws built."""
    path = check_log_file(file, "--from")
    try:
        with RunLog(path) as log:
            text = log.metadata().get("config", {}).get("toml")
    except (OSError, ValueError, EOFError, struct.error, KeyError) as exc:
        raise ConfigError(f"{file}: cannot be read as an MCAP log ({exc}); if its writer was "
                          "killed, swarm log recover rewrites it") from None
    if text is None:
        raise ConfigError(f"{file}: no config in its metadata: not a run log of swarm")
    try:
        return parse_config(tomllib.loads(text), f"{file} (metadata)")
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{file} (metadata): the config is no TOML: {exc}") from None


def check_fork(cfg: Config, spec: ForkSpec) -> None:
    """The fork can be: every robot of its config is in the snapshot's world (or still to
    join), every robot driven then has a controller's snapshot of ours, and world and
    every controller restore from it (a dry run of the restore); else one line."""
    snap: RunSnapshot = spec.snapshot
    sc = to_scenario(cfg)
    where = f"{spec.file}: the snapshot of tick {spec.tick}"
    try:
        lockstep = Lockstep.restored(sc, cfg.sim.seed, snap.world)
        lockstep.take_history(snap.clocks)
    except SnapshotError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    world = lockstep.world
    for robot in sc.follower_ids:
        if robot not in world.poses:
            raise ConfigError(f"--set: {robot} is not in the log's world at tick {spec.tick}: "
                              "a fork cannot add a robot (swarm join can)")
    ours = {"leader", *sc.follower_ids, *sc.scheduled_join_ids}
    for robot in world.poses:
        if robot in snap.controllers and robot not in ours:
            raise ConfigError(f"{where}: {robot} is no robot of the fork's config (it joined "
                              "by hand, swarm join, or a change took it out): a fork restores "
                              "the config's robots and its scheduled joins only")
        if robot not in snap.controllers and robot not in lockstep.parked:
            raise ConfigError(f"{where}: holds no state of {robot}, which world drove then "
                              "(a controller of someone else's, --external?): a fork cannot "
                              "restore it")
    try:
        restore_controllers(sc, cfg.sim.seed, lockstep, snap, leader_path(snap, sc))
    except SnapshotError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def fork_controllers(sc: Scenario, snap: RunSnapshot) -> list[str]:
    """The controllers a fork starts (module docstring), in the launcher's order."""
    world_robots = {row[0] for row in snap.world["world"]["poses"]}
    return [r for r in ["leader", *sc.follower_ids, *sc.scheduled_join_ids]
            if r in snap.controllers or (r != "leader" and r not in world_robots)]


#: The folder of a distributed fork's run folder that holds each process's file of the
#: snapshot it starts from.
RESTORE_DIR = "restore"


def write_restore_files(spec: ForkSpec, out_dir: Path, controllers: Sequence[str],
                        history: bool = False) -> Fork:
    """``RUN_DIR/restore/<process>.msgpack`` for world and each of ``controllers``: its
    snapshot's parts as logged, and a controller's the clocks it names (world's: every
    clock before the tick if ``history``, for the run's own metrics)
    (:func:`swarm.bus.codec.restore_msg`); what the fork's processes start with."""
    snap: RunSnapshot = spec.snapshot
    folder = out_dir / RESTORE_DIR
    files: dict[str, str] = {}
    for owner in ["world", *(r for r in controllers if r in snap.controllers)]:
        state = snap.controllers.get(owner)
        # world's: every clock before the tick, if it was read (the run's own metrics)
        ticks = referenced_ticks(state) if state is not None else \
            set(range(snap.tick)) if history else set()
        clocks = [snap.clock_payloads[k] for k in sorted(ticks)]
        path = folder / f"{owner}.msgpack"
        write_file_atomic(path, _writer(restore_msg(owner, snap.parts[owner], clocks)))
        files[owner] = str(path)
    prelude = () if snap.path_payload is None else (("path/leader", snap.path_payload),)
    return Fork(files, spec.metadata(), prelude)


def _writer(data: bytes) -> Callable[[Path], None]:
    """What writes ``data`` into the file at a path (:func:`write_file_atomic`'s)."""
    def write(path: Path) -> None:
        path.write_bytes(data)
    return write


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
        if robot not in known:
            raise SnapshotError(f"state/{robot}", "a controller of no robot of the config "
                                "(joined by hand?)")
    get = poses_of(snap)
    for c in out:
        state = snap.controllers.get(c.robot)
        if state is not None:
            c.restore(state, get, snap.tick)
    return out


def fork_in_process(sc: Scenario, seed: int, snap: RunSnapshot,
                    progress: Callable[[World], None] | None = None,
                    sink: Sink | None = None, keep_trajectory: bool = False) -> RunOutcome:
    """Run ``sc`` in this process from the snapshot ``snap`` on (a
    :class:`SnapshotError` if it cannot be restored into ``sc``); its outcome."""
    wall0 = time.perf_counter()
    lockstep = Lockstep.restored(sc, seed, snap.world)
    lockstep.take_history(snap.clocks)
    path = leader_path(snap, sc)
    controllers = restore_controllers(sc, seed, lockstep, snap, path)
    if sink is not None and snap.path_payload is not None:
        sink("path/leader", 0.0, snap.path_payload)  # the log reads alone
    io = DirectIO(lockstep, controllers, path, sink, progress, keep_trajectory)
    ending = run_lockstep(lockstep, io)
    w = lockstep.world
    return RunOutcome(ending.completed, w.tick, w.time, time.perf_counter() - wall0, w, path,
                      io.trajectory, io.events, ending.reason, io.done)
