"""The in-process reference run: every role in one process, same model code.

The tick sequence and the fault layer are the distributed run's
(:func:`swarm.model.lockstep.run_lockstep`); here the controllers are called
directly, in the order the bus would deliver to them. ``sink`` receives what
the distributed run's log holds, byte for byte (:mod:`swarm.logs.layout`: the
clock, the tick's ``notes`` and ``cmds`` records, the path, the events), so both
can be logged and compared.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarm.bus.codec import clock_msg, cmd_msg, cmds_msg, event_msg, path_msg
from swarm.logs.layout import notes_msg
from swarm.model.controllers import Command, plan_for
from swarm.model.lockstep import Lockstep, run_lockstep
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
                 progress: Callable[[World], None] | None, keep_trajectory: bool) -> None:
        self.world = lockstep.world
        self.controllers = controllers
        self.path = path
        self.sink = sink
        self.progress = progress
        self.trajectory = Trajectory(lockstep.scenario.dt_s)
        self.keep_trajectory = keep_trajectory
        self.events: list[dict[str, Any]] = []
        self.done: dict[str, Any] = {}
        self.received: dict[str, Command] = {}
        self.faults: dict[str, dict[str, str]] = {}

    def event(self, kind: str, body: dict[str, Any]) -> None:
        w = self.world
        if kind == "done":
            self.done = body
        else:
            self.events.append({"kind": kind, "t": w.time, "tick": w.tick, **body})
        if self.sink is not None:
            self.sink(f"event/{kind}", w.time, event_msg(w.time, w.tick, body))
            if kind == "start":  # the planner's path goes out when the run starts
                self.sink("path/leader", 0.0, path_msg("leader", self.path))

    def publish(self, lockstep: Lockstep) -> None:
        """Clock and notes out, then every controller answers the clock (the last one
        too, as on the bus), and the tick's commands go out in one ``cmds`` record, in
        the clock's order: the log's records of the tick."""
        w, sink = self.world, self.sink
        t = w.time
        if sink is not None:
            sink("clock", t, clock_msg(w.tick, t, w.poses))
            notes = lockstep.notes
            sink("notes", t, notes_msg(w.tick, t, {r: n for r in w.poses
                                                   if (n := notes.get(r))}))
        if self.keep_trajectory:
            self.trajectory.recorder.record(w.tick, t, w.poses)
        self.received, self.faults = {}, {}
        seen = dict(w.poses)  # one copy a tick, as one clock is one message for them all
        sent: dict[str, bytes] = {}
        for c in self.controllers:
            if c.robot not in w.poses:
                continue
            (v, omega), info = c.step(w.tick, t, seen)
            self.received[c.robot] = (v, omega)
            if "law_fault" in info:
                self.faults[c.robot] = info["law_fault"]
            if sink is not None:
                sent[c.robot] = cmd_msg(w.tick, t, v, omega, info)
        if sink is not None:
            sink("cmds", t, cmds_msg(w.tick, t, [(r, sent[r]) for r in w.poses if r in sent]))
        if self.keep_trajectory:
            self.trajectory.recorder.record_commands(self.received)

    def collect(self, tick: int) -> Mapping[str, Command]:
        return self.received

    def law_faults(self) -> Mapping[str, Mapping[str, str]]:
        return self.faults

    def after_step(self, lockstep: Lockstep) -> None:
        if self.progress is not None:
            self.progress(self.world)


def run_in_process(sc: Scenario, seed: int, progress: Callable[[World], None] | None = None,
                   keep_trajectory: bool = True, sink: Sink | None = None) -> RunOutcome:
    """Run the whole scenario in this process and return its outcome (with every
    tick's poses in ``trajectory`` if ``keep_trajectory``; ``sink``: what the log
    holds, see :meth:`DirectIO.publish`)."""
    wall0 = time.perf_counter()
    path = plan_for(sc)
    lockstep = Lockstep(sc, seed)
    io = DirectIO(lockstep, make_controllers(sc, path, seed), path, sink, progress,
                  keep_trajectory)
    ending = run_lockstep(lockstep, io)
    w = lockstep.world
    return RunOutcome(ending.completed, w.tick, w.time, time.perf_counter() - wall0, w, path,
                      io.trajectory, io.events, ending.reason, io.done)
