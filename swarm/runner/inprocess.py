"""The in-process reference run: every role in one process, same model code.

The tick sequence and the fault layer are the distributed run's
(:func:`swarm.model.lockstep.run_lockstep`); here the controllers are called
directly, in the order the bus would deliver to them. ``sink`` receives what
the distributed run's log holds, byte for byte (:mod:`swarm.logs.layout`: the
clock, the tick's ``notes`` and ``cmds`` records, the path, the events), so both
can be logged and compared.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarm.bus.codec import clock_msg, cmd_msg, cmds_msg, event_msg, path_msg, state_msgs
from swarm.logs.layout import notes_msg
from swarm.model.batchstep import BatchStepper
from swarm.model.controllers import Command, plan_for
from swarm.model.lockstep import Ending, Lockstep, run_lockstep
from swarm.model.runtime import ObservingController, follower_observer, leader_observer
from swarm.model.scenario import Scenario
from swarm.model.trajectory import TrajectoryRecorder
from swarm.model.world import World

#: sink(key leaf, sim time s, payload bytes), e.g. ("clock", 1.25, b"...")
Sink = Callable[[str, float, bytes], None]


@dataclass
class Trajectory:
    """Per-tick record of a run: ``as_array()[k, i]`` = (x, y, θ) of ``robot_ids[i]`` at
    tick k, NaN before a robot joined (:class:`~swarm.model.trajectory.TrajectoryRecorder`)."""

    dt: float
    recorder: TrajectoryRecorder = field(default_factory=TrajectoryRecorder)

    @property
    def robot_ids(self) -> list[str]:
        """Every robot that was in the run, in the order they came."""
        return self.recorder.robot_ids

    def as_array(self) -> np.ndarray:
        return self.recorder.array()


@dataclass
class RunOutcome:
    completed: bool
    ticks: int
    sim_time_s: float
    wall_time_s: float
    world: World
    path: list[tuple[float, float]]
    trajectory: Trajectory
    events: list[dict[str, Any]] = field(default_factory=list)
    reason: str = ""
    done: dict[str, Any] = field(default_factory=dict)


def make_controllers(sc: Scenario, path: list[tuple[float, float]], seed: int
                     ) -> list[ObservingController]:
    """The leader, every follower and every follower of a scheduled join."""
    return [leader_observer(sc, path, seed)] + [
        follower_observer(sc, robot, seed)
        for robot in sc.follower_ids + sc.scheduled_join_ids]


class DirectIO:
    """The lockstep's I/O when every controller lives in this process."""

    def __init__(self, lockstep: Lockstep, controllers: list[ObservingController],
                 path: list[tuple[float, float]], sink: Sink | None,
                 progress: Callable[[World], None] | None, keep_trajectory: bool,
                 batch: bool = True) -> None:
        self.lockstep = lockstep
        self.world = lockstep.world
        self.controllers = controllers
        self.stepper = BatchStepper(controllers, batch)  # a batch law's followers at once
        self.path = path
        self.sink = sink
        self.progress = progress
        self.trajectory = Trajectory(lockstep.scenario.dt_s)
        self.keep_trajectory = keep_trajectory
        self.events: list[dict[str, Any]] = []
        self.done: dict[str, Any] = {}
        self.received: Mapping[str, Command] = {}
        self.faults: dict[str, dict[str, str]] = {}

    def event(self, kind: str, body: dict[str, Any]) -> None:
        w = self.world
        if kind == "done":
            self.done = body
        else:
            self.events.append({"kind": kind, "t": w.time, "tick": w.tick, **body})
        self.lockstep.count(f"event/{kind}")
        if self.sink is not None:
            self.sink(f"event/{kind}", w.time, event_msg(w.time, w.tick, body))
            if kind == "start":  # the planner's path goes out when the run starts
                self.sink("path/leader", 0.0, path_msg("leader", self.path))

    def publish(self, lockstep: Lockstep) -> None:
        """Clock and notes out, then every controller answers the clock (the last one
        too, as on the bus; at a snapshot tick each one's ``state/<robot>`` parts first),
        and the tick's commands go out in one ``cmds`` record, in the clock's order: the
        log's records of the tick."""
        w, sink = self.world, self.sink
        t = w.time
        lockstep.count("clock")
        lockstep.count("poses")
        if sink is not None:
            sink("clock", t, clock_msg(w.tick, t, w.poses))
            notes = lockstep.notes
            sink("notes", t, notes_msg(w.tick, t, {r: n for r in w.poses
                                                   if (n := notes.get(r))}))
        if self.keep_trajectory:
            self.trajectory.recorder.record(w.tick, t, w.poses)
        sent = self._answer(lockstep.snapshot_due())
        if sink is not None:
            sink("cmds", t, cmds_msg(w.tick, t, [(r, sent[r]) for r in w.poses if r in sent]))
        if self.keep_trajectory:
            self.trajectory.recorder.record_commands(self.received)

    def _answer(self, states: bool) -> dict[str, bytes]:
        """Every controller in the world answers the clock of the tick (its state first,
        at a snapshot tick, if ``states``, as a node puts it: taken before any law of the
        tick ran, logged before the tick's ``cmds``, in the order a node puts it); the
        commands' payloads, for the tick's ``cmds`` record."""
        w, sink = self.world, self.sink
        t = w.time
        snapshots = {c.robot: state_msgs(w.tick, t, c.snapshot()) for c in self.controllers
                     if c.robot in w.poses} if states and sink is not None else {}
        seen = dict(w.poses)  # one copy a tick, as one clock is one message for them all
        steps = self.stepper.step(w.tick, t, seen, w.poses)
        self.received, self.faults = steps.commands, steps.faults
        sent: dict[str, bytes] = {}
        if sink is not None:
            for (robot, (v, omega)), info in zip(steps.commands.items(), steps.infos,
                                                 strict=True):
                for part in snapshots.get(robot, ()):
                    sink(f"state/{robot}", t, part)
                sent[robot] = cmd_msg(w.tick, t, v, omega, info)
        return sent

    def collect(self, tick: int) -> Mapping[str, Command]:
        for robot in self.received:  # taken in: what world relays to the log, counted
            self.lockstep.count(f"cmd/{robot}")
        return self.received

    def snapshot(self, lockstep: Lockstep) -> None:
        """World's snapshot to the sink; counted with or without one (world's node puts
        it whether or not anyone logs it, and ``done`` says so alike)."""
        w = self.world
        parts = state_msgs(w.tick, w.time, lockstep.snapshot())
        if self.sink is not None:
            for data in parts:
                self.sink("state/world", w.time, data)
        lockstep.count("state/world", len(parts))

    def law_faults(self) -> Mapping[str, Mapping[str, str]]:
        return self.faults

    def after_step(self, lockstep: Lockstep) -> None:
        if self.progress is not None:
            self.progress(self.world)


class PastDeadline(Exception):
    """An in-process run past its wall-clock limit (raised by :func:`wall_deadline`'s
    callback, out of the run)."""


def wall_deadline(limit_s: float) -> Callable[[World], None]:
    """A ``progress`` callback for :func:`run_in_process` (or ``show`` for a recorded
    run) that raises :class:`PastDeadline` once ``limit_s`` s of wall time have gone by
    since it was made: the run stops between two ticks."""
    end = time.monotonic() + limit_s

    def check(_world: World) -> None:
        if time.monotonic() > end:
            raise PastDeadline
    return check


def run_in_process(sc: Scenario, seed: int, progress: Callable[[World], None] | None = None,
                   keep_trajectory: bool = True, sink: Sink | None = None,
                   batch: bool = True) -> RunOutcome:
    """Run the whole scenario in this process and return its outcome (with every
    tick's poses in ``trajectory`` if ``keep_trajectory``; ``sink``: what the log
    holds, see :meth:`DirectIO.publish`; ``batch``: False steps every follower alone, as a
    distributed run does, instead of a batch law's all at once: the same run)."""
    wall0 = time.perf_counter()
    path = plan_for(sc)
    lockstep = Lockstep(sc, seed)
    io = DirectIO(lockstep, make_controllers(sc, path, seed), path, sink, progress,
                  keep_trajectory, batch)
    ending = _without_rescanning(lambda: run_lockstep(lockstep, io))
    w = lockstep.world
    return RunOutcome(ending.completed, w.tick, w.time, time.perf_counter() - wall0, w, path,
                      io.trajectory, io.events, ending.reason, io.done)


def _without_rescanning(run: Callable[[], Ending]) -> Ending:
    """``run()`` with the objects made so far (the controllers, laws and links of every
    robot) kept out of the garbage collector's full collections (``gc.freeze``) until it
    returns: they live through the run, and at 10,000 robots the collections that
    looked at them again and again were a fifth of the run's time (measured: 0.89 s of
    4.0 s for 30 ticks; 0.13 s frozen). Not when the caller has frozen objects itself
    (unfreezing would thaw those too)."""
    freeze = gc.get_freeze_count() == 0
    if freeze:
        gc.freeze()
    try:
        return run()
    finally:
        if freeze:
            gc.unfreeze()
