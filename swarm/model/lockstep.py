"""The lockstep, shared by the world node, the in-process run and the RL environment.

:class:`Lockstep` holds world's truth (:class:`World`), world's side of the
command links (:class:`WorldInput`), the robots that are parked (their
controller is gone: they hold still and stay obstacles for the others), the
joins scheduled in the scenario, and the rule for when a run is over.

:func:`run_lockstep` is the one tick sequence. Tick k, first half
(:func:`open_tick`): add the robots joining now and check collisions (events),
publish the poses and the clock of tick k, measure the paper's errors of tick k,
end the run if it is over; second half (:func:`close_tick`): collect the commands
for tick k, apply what the simulated network delivered and integrate eq. (1) to
k + 1. How poses go out and commands come in is the caller's (:class:`TickIO`):
the bus for the world node, direct calls for the in-process run, an agent's
action for the RL environment (``swarm.env``), which calls the two halves itself.

At a snapshot tick (a multiple of the scenario's ``snapshot_every_ticks``) the tick
begins with world's snapshot: its state at the start of the tick, before anything
of the tick happened (:meth:`Lockstep.snapshot`). A lockstep restored from one
(:meth:`Lockstep.restored`) goes on from that tick as the run it was taken from did:
its messages from there on are that run's, byte for byte. World counts what it puts
on each key of the log (:attr:`Lockstep.counts`, in ``done``: ``swarm log verify``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from swarm.model.controllers import Command
from swarm.model.formation import slot_clash, slot_refusal
from swarm.model.joiners import Joiners
from swarm.model.kinematics import Pose
from swarm.model.metric_plugins import RunTrajectory, compute_metrics
from swarm.model.metrics import ArrayMetrics, Metrics
from swarm.model.runtime import NOTE_FIELDS, WorldInput
from swarm.model.scenario import MAX_ROBOTS, RESERVED_IDS, FollowerSpec, Scenario, Slot
from swarm.model.snapshot import (
    SNAPSHOT_VERSION,
    Fields,
    SnapshotError,
    check_version,
    integer,
    number,
    plain,
    pose,
    string,
)
from swarm.model.trajectory import TrajectoryRecorder
from swarm.model.world import VECTOR_FROM_ROBOTS, World

#: An event of the run: its kind (``join``, ``collision``, ...) and its body.
Event = tuple[str, dict[str, Any]]


@dataclass
class Ending:
    """How a run ended: converged (``completed``) or not, and why."""

    completed: bool
    reason: str


#: The fields of a note's ``cmd_rx`` (what the link did to the command it holds).
_RX_FIELDS = frozenset({"dropped", "delay"})


def note(value: Any, field: str, tick: int) -> dict[str, Any]:
    """A robot's note of a snapshot of tick ``tick``: a map of :data:`NOTE_FIELDS` only
    (one holding ``x`` would overwrite the position in world's ``poses``), each of the
    kind world writes: ``cmd_tick`` a tick before ``tick`` or −1, ``cmd_rx``
    ``{dropped: bool, delay: float ≥ 0}``, ``stale`` and ``parked`` true or false. So
    no note is longer than world's ``poses`` bound allows
    (:func:`swarm.bus.codec.poses_bytes_max`), and every one passes the bus's checks. A
    :class:`SnapshotError` names the first wrong field."""
    data = plain(Fields(value, field).data, field)
    f = Fields(data, field)
    f.only(NOTE_FIELDS, "a note")
    if "cmd_tick" in data:
        f.integer("cmd_tick", -1, tick - 1)  # (the notes of the step of tick - 1)
    for flag in ("stale", "parked"):
        if flag in data:
            f.flag(flag)
    if "cmd_rx" in data:
        rx = f.sub("cmd_rx")
        rx.only(_RX_FIELDS, "cmd_rx")
        rx.flag("dropped")
        delay = rx.get("delay")
        if type(delay) is not float:
            raise SnapshotError(f"{rx.at}.delay", f"expected a float, got {type(delay).__name__}")
        if not rx.number("delay") >= 0.0:
            raise SnapshotError(f"{rx.at}.delay", "a delay is >= 0 s")
    return dict(data)


@dataclass
class Lockstep:
    """World's side of the lockstep for scenario ``scenario`` and run seed ``seed``.

    ``hold_open_s``: the run does not end before this simulated time (s), so
    that followers can join by hand.
    """

    scenario: Scenario
    seed: int
    world: World = field(init=False)
    input: WorldInput = field(init=False)
    parked: set[str] = field(default_factory=set)
    #: parked robots a spawn request added whose joiner never announced itself (or that
    #: stalled JOINER_STALLS times, swarm.model.joiners): not of
    #: the configured swarm, so they fail no run (:meth:`park_joiner`)
    unannounced: set[str] = field(default_factory=set)
    #: the robots added by hand and world's rules for them (kept by swarm.nodes.world)
    joiners: Joiners = field(default_factory=Joiners)
    leader_lost_at: float | None = None
    hold_open_s: float = 0.0
    notes: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: robot -> {"law", "reason"}: parked for good, its law at fault (driver.py)
    law_faults: dict[str, dict[str, str]] = field(default_factory=dict)
    #: key of the log -> how many messages world has put on it (``clock``, ``poses``,
    #: ``cmd/<robot>`` taken in, ``event/<kind>``, ``state/world``): the caller counts
    counts: dict[str, int] = field(default_factory=dict)
    #: the tick of the snapshot this lockstep was restored from (None: it began at 0)
    restored_at: int | None = None
    _pending: list[tuple[str, Pose, Slot]] = field(default_factory=list)

    def __post_init__(self) -> None:
        sc = self.scenario
        self.world = World.from_scenario(sc)
        self.world.seed = self.seed
        self.input = WorldInput(sc.faults, list(self.world.poses), self.seed)
        self.max_ticks = sc.max_ticks
        # as arrays for a large swarm (the same figures; below, a loop costs less)
        large = 1 + len(sc.followers) + len(sc.joins) > VECTOR_FROM_ROBOTS
        self.metrics: Metrics | ArrayMetrics = (ArrayMetrics if large else Metrics)(
            sc.dt_s, sc.settle_band_m, sc.settle_band_rad)
        # every tick's poses, only for a run with metrics of its own (they need them)
        self.trajectory = TrajectoryRecorder() if sc.metric_plugins else None
        self.schedule: dict[int, list[FollowerSpec]] = {}
        for j in sc.joins:
            self.schedule.setdefault(j.tick, []).append(j.follower)

    @property
    def tick(self) -> int:
        """The current tick."""
        return self.world.tick

    def count(self, key: str, n: int = 1) -> None:
        """World has put ``n`` more messages on ``key`` of the log."""
        self.counts[key] = self.counts.get(key, 0) + n

    def snapshot_due(self) -> bool:
        """Whether this tick begins with a snapshot."""
        every = self.scenario.snapshot_every_ticks
        return every > 0 and self.tick % every == 0

    def snapshot(self) -> dict[str, Any]:
        """World's state at the start of this tick, before its joins, its events and its
        clock: everything the run needs to go on from here (module docstring)."""
        return {"version": SNAPSHOT_VERSION, "tick": self.tick, "seed": self.seed,
                "world": self.world.snapshot(), "links": self.input.snapshot(),
                "metrics": self.metrics.snapshot(), "parked": sorted(self.parked),
                "unannounced": sorted(self.unannounced), "leader_lost_at": self.leader_lost_at,
                "notes": [[r, note] for r, note in self.notes.items()],
                "law_faults": [[r, f["law"], f["reason"]] for r, f in self.law_faults.items()],
                "pending": [[r, *p, s.d, s.phi, s.reference] for r, p, s in self._pending],
                "counts": [[k, n] for k, n in sorted(self.counts.items())],
                "joiners": self.joiners.snapshot()}

    @classmethod
    def restored(cls, scenario: Scenario, seed: int, state: Mapping[str, Any],
                 hold_open_s: float = 0.0) -> Lockstep:
        """The lockstep of :meth:`snapshot`'s ``state`` for ``scenario`` (the run's, or
        one with changes) and ``seed``; a :class:`SnapshotError` names the first field of
        ``state`` that is wrong. The joins of the scenario still to come are those at or
        after the snapshot's tick."""
        layout = check_version(state, "world")
        f = Fields(state, "world")
        out = cls(scenario, seed, hold_open_s=hold_open_s)
        out.world.restore(f.sub("world"))
        if f.integer("tick") != out.world.tick:
            raise SnapshotError("world.tick", f"{f.integer('tick')}, but its world is at "
                                f"tick {out.world.tick}")
        out.restored_at = out.world.tick
        out.input.restore(f, "links", out.world.tick)
        out.metrics.restore(f, "metrics")
        out._restore_sets(f)
        out._restore_joiners(f, layout)
        out.schedule = {k: v for k, v in out.schedule.items() if k >= out.tick}
        return out

    def _restore_joiners(self, f: Fields, layout: int) -> None:
        """World's rules for the robots added by hand, held to the rest of the snapshot:
        each is in the world (or spawning at the tick) and no robot of the scenario, one
        given up on is parked apart (``unannounced``), and every robot parked apart is
        one of them. Layout 1 held no rules: its robots added by hand are the world's
        that the scenario does not name, with no stalls counted (what it did not keep is
        lost)."""
        ours = {"leader", *self.scenario.follower_ids, *self.scenario.scheduled_join_ids}
        there = set(self.world.poses) | {r for r, _, _ in self._pending}
        if layout < 2:
            self.joiners.added = there - ours
        else:
            rules = f.sub("joiners")
            self.joiners.restore(rules)
            for i, r in enumerate(rules.seq("added")):
                if r in ours or r not in there:
                    raise SnapshotError(rules.place("added", i), f"{r} is a robot of the "
                                        "config, not one added by hand" if r in ours else
                                        f"{r} is not in the world")
            for i, r in enumerate(rules.seq("given_up")):
                if r not in self.unannounced:
                    raise SnapshotError(rules.place("given_up", i), f"{r} is not parked "
                                        "apart (world.unannounced)")
        for i, r in enumerate(f.seq("unannounced")):
            if r not in self.joiners.added:
                raise SnapshotError(f.place("unannounced", i), f"{r} is no robot added by "
                                    "hand")

    def take_history(self, clocks: Mapping[int, Mapping[str, Pose]]) -> None:
        """The poses of the ticks before a restored lockstep's (``clocks``: tick ->
        every robot's pose then), for the run's own metrics, which see every tick of the
        run (nothing to do for a run without them). A :class:`SnapshotError` if one is
        missing."""
        if self.trajectory is None or self.restored_at is None or len(self.trajectory):
            return
        for tick in range(self.restored_at):
            if tick not in clocks:
                raise SnapshotError("clocks", f"the clock of tick {tick} is not at hand (the "
                                    "run's own metrics need every tick's poses)")
            self.trajectory.record(tick, tick * self.scenario.dt_s, clocks[tick])

    def _restore_sets(self, f: Fields) -> None:
        """The parked robots, notes, law faults, spawns and counts of a snapshot."""
        self.parked = {string(r, f.place("parked", i)) for i, r in enumerate(f.seq("parked"))}
        self.unannounced = {string(r, f.place("unannounced", i))
                            for i, r in enumerate(f.seq("unannounced"))}
        self.leader_lost_at = f.opt_number("leader_lost_at")
        self.notes = {r: note(row[1], f.place("notes", i, 1), self.world.tick)
                      for i, (r, row) in enumerate(f.rows("notes", 2))}
        self.law_faults = {r: {"law": string(row[1], f.place("law_faults", i, 1)),
                               "reason": string(row[2], f.place("law_faults", i, 2))}
                           for i, (r, row) in enumerate(f.rows("law_faults", 3))}
        self._pending = []
        for i, (r, row) in enumerate(f.rows("pending", 7)):
            at = f.place("pending", i)
            self._pending.append((r, pose(row, at, 1), Slot(
                number(row[4], f"{at}[4]"), number(row[5], f"{at}[5]"),
                string(row[6], f"{at}[6]"))))
        self.counts = {key: integer(row[1], f.place("counts", i, 1))
                       for i, (key, row) in enumerate(f.rows("counts", 2))}

    def begin_tick(self) -> list[Event]:
        """Robots joining now, then new collisions: the events of this tick."""
        events: list[Event] = []
        joins = [(f.id, f.start, f.slot) for f in self.schedule.pop(self.tick, [])]
        for robot, start, slot in joins + self._pending:
            self.world.add_robot(robot, start, slot)
            self.input.add(robot)
            self.parked.discard(robot)
            events.append(("join", {"robot": robot, "pose": list(start), "d": slot.d,
                                    "phi": slot.phi}))
        self._pending.clear()
        for c in self.world.check_collisions():
            events.append(("collision", c))
        return events

    def measure(self) -> None:
        """The paper's errors of this tick, into the run's metrics: once the clock is
        out (nobody waits for them; world's controllers wait for the clock); the tick's
        poses kept for the run's own metrics, if it has any."""
        w = self.world
        if isinstance(self.metrics, ArrayMetrics) and len(w.poses) > VECTOR_FROM_ROBOTS:
            robots, e_d, e_a, xy = w.error_arrays()  # every robot at once: the same sums
            self.metrics.errors_of(self.tick, robots, e_d, e_a, xy[:, 0], xy[:, 1])
        else:
            self.metrics.errors(self.tick, w.poses, w.errors())
        if self.trajectory is not None:
            self.trajectory.record(self.tick, self.world.time, self.world.poses)

    def ids_to_come(self) -> list[str]:
        """The robots not in the world yet that will be: those spawned for the next
        tick, then the config's joins still due."""
        return [r for r, _, _ in self._pending] + \
            [f.id for specs in self.schedule.values() for f in specs]

    def spawn_refusal(self, robot: str, pose: Pose, slot: Slot | None = None) -> str | None:
        """Why a robot may not be spawned at ``pose`` now, to hold ``slot`` (None: it
        may). A slot must be one the formation can settle in: at the leader's goal, on
        the map and clear of every obstacle (as a config's are)."""
        w = self.world
        if robot in w.poses or any(p[0] == robot for p in self._pending):
            return f"a robot named {robot!r} is already in the run"
        if robot in RESERVED_IDS:
            return f"{robot!r} is a reserved name ({', '.join(RESERVED_IDS)})"
        to_come = {f.id: tick for tick, specs in self.schedule.items() for f in specs}
        if robot in to_come:
            return (f"{robot!r} is a scheduled join of this run (at t = "
                    f"{to_come[robot] * self.scenario.dt_s:g} s)")
        if len(w.poses) + len(self._pending) + len(to_come) >= MAX_ROBOTS:
            return (f"the run has {MAX_ROBOTS:,} robots with those still to join, the most "
                    "one run may have")
        if not all(math.isfinite(v) for v in pose):
            return "the start pose must be finite"
        m = self.scenario.map
        if not m.contains(pose[0], pose[1]):
            return f"start ({pose[0]:g}, {pose[1]:g}) is outside the map {list(m.bounds)}"
        gap = w.obstacles.distance(pose[0], pose[1]) - w.radius
        if gap < 0:
            return f"start ({pose[0]:g}, {pose[1]:g}) is inside an obstacle"
        # the robots there now and those added with it when the next tick begins: the
        # current one's, before tick 0 has begun (later, its joins are out of schedule)
        arriving = [(r, p) for r, p, _ in self._pending] + \
            [(f.id, f.start) for k in (self.tick, self.tick + 1)
             for f in self.schedule.get(k, [])]
        for other, p in [*w.poses.items(), *arriving]:
            if math.hypot(p[0] - pose[0], p[1] - pose[1]) < 2 * w.radius:
                return f"start ({pose[0]:g}, {pose[1]:g}) collides with {other}"
        if slot is None:
            return None
        return slot_refusal(self.scenario.leader_goal, slot.d, slot.phi, m.bounds,
                            w.obstacles, w.radius) or \
            slot_clash(slot.d, slot.phi, self.slots_held(), self.scenario.apf.eps0_robot)

    def slots_held(self) -> dict[str, tuple[float, float]]:
        """Every follower's slot (d m, phi rad), now or to come: the robots in the world
        (parked ones too: a parked robot keeps its slot), those spawned for the next
        tick, and the config's joins still due. A new robot's slot must keep clear of
        them all (:func:`~swarm.model.formation.slot_clash`)."""
        held = {r: (s.d, s.phi) for r, s in self.world.slots.items()}
        held.update((r, (s.d, s.phi)) for r, _, s in self._pending)
        held.update((f.id, (f.slot.d, f.slot.phi))
                    for specs in self.schedule.values() for f in specs)
        return held

    def spawn(self, robot: str, pose: Pose, slot: Slot) -> None:
        """Add a follower at the start of the next tick (check :meth:`spawn_refusal` first)."""
        self._pending.append((robot, pose, slot))

    def park(self, robot: str) -> bool:
        """The robot's controller is gone: hold it still. True if it was moving."""
        if robot not in self.world.poses or robot in self.parked:
            return False
        self.parked.add(robot)
        if robot == "leader" and self.leader_lost_at is None:
            self.leader_lost_at = self.world.time
        return True

    def park_joiner(self, robot: str) -> bool:
        """Park a robot that a spawn request added and whose joiner never announced
        itself (or stalled too often: world's rule): it is held still like any parked
        robot, but it is no robot of the configured swarm and fails no run
        (``parked_joiners`` of ``done``)."""
        if not self.park(robot):
            return False
        self.unannounced.add(robot)
        return True

    def unpark(self, robot: str) -> None:
        """The robot's controller is back: drive it again (a leader is no longer lost);
        not a robot whose law was at fault: that one stays parked."""
        if robot in self.law_faults:
            return
        self.parked.discard(robot)
        self.unannounced.discard(robot)
        if robot == "leader":
            self.leader_lost_at = None

    def ending(self) -> Ending | None:
        """Whether the run is over at this tick, and how."""
        w = self.world
        if w.time < self.hold_open_s:
            return None
        # (every follower while none is parked: no set of 10,000 made a tick)
        active = {r for r in w.slots if r not in self.parked} if self.parked else None
        if self.leader_lost_at is not None:
            if all(w.follower_settled(r) for r in (w.slots if active is None else active)):
                return Ending(False, f"leader lost at t = {self.leader_lost_at:.2f} s; "
                                     "followers holding their slots")
            return self._timeout()
        if w.done(active):
            if self.parked - self.unannounced:
                return Ending(False, "converged, but parked: " + self._parked_list())
            return Ending(True, "converged")
        return self._timeout()

    def _parked_list(self) -> str:
        """The parked robots, each with its law's fault if that is why."""
        out = []
        for robot in sorted(self.parked - self.unannounced):  # a joiner of none: not lost
            fault = self.law_faults.get(robot)
            out.append(robot if fault is None else
                       f"{robot} (law fault: {fault['law']} {fault['reason']})")
        return ", ".join(out)

    def done_payload(self, ending: Ending) -> dict[str, Any]:
        """What ``event/done`` says of the run (the launcher builds result.json from it)."""
        w = self.world
        done = {"completed": ending.completed, "reason": ending.reason, "ticks": w.tick,
                "sim_time_s": w.time, "poses": {r: list(p) for r, p in w.poses.items()},
                "slots": {r: [s.d, s.phi] for r, s in w.slots.items()},
                "parked": sorted(self.parked - self.unannounced), "collisions": w.collisions,
                "min_separation_m": w.min_separation,
                "min_obstacle_clearance_m": w.min_clearance,
                "metrics": self.metrics.summary(w.tick), **self._own_metrics()}
        if self.unannounced:  # only then: a run without one says what it always said
            done["parked_joiners"] = sorted(self.unannounced)
        done["counts"] = self.done_counts()
        return done

    def done_counts(self) -> dict[str, int]:
        """What world has put on each key of the log, by key, ``done`` itself counted:
        ``event/done``'s ``counts``."""
        counts = dict(self.counts)
        counts["event/done"] = counts.get("event/done", 0) + 1
        return dict(sorted(counts.items()))

    def _own_metrics(self) -> dict[str, Any]:
        """The run's own metrics (``custom_metrics``) and their plug-ins' errors
        (``metric_errors``), for a scenario that has any; nothing otherwise."""
        names = self.scenario.metric_plugins
        if not names or self.trajectory is None:
            return {}
        rec = self.trajectory
        run = RunTrajectory(tuple(rec.robot_ids), np.array(rec.ticks, dtype=np.int64),
                            np.array(rec.times_s), rec.array(), self.scenario.dt_s)
        values, errors = compute_metrics(names, run, self.scenario)
        return {"custom_metrics": values, "metric_errors": errors}

    def _timeout(self) -> Ending | None:
        if self.tick >= self.max_ticks:
            why = f"not converged after {self.scenario.max_time_s:g} s"
            if self.law_faults:
                why += "; parked: " + self._parked_list()
            return Ending(False, why)
        return None

    def take_law_faults(self, faults: Mapping[str, Mapping[str, str]]) -> list[Event]:
        """Park each robot whose controller reports its law at fault (for good: a
        ``law_fault`` event, once); ``faults``: robot -> {"law", "reason"}."""
        events: list[Event] = []
        for robot, fault in faults.items():
            if robot in self.law_faults or robot not in self.world.poses:
                continue
            self.law_faults[robot] = {"law": str(fault["law"]), "reason": str(fault["reason"])}
            self.park(robot)
            events.append(("law_fault", {"robot": robot, **self.law_faults[robot]}))
        return events

    def step(self, received: Mapping[str, Command],
             law_faults: Mapping[str, Mapping[str, str]] | None = None) -> list[Event]:
        """Park the robots whose law is at fault (``law_faults``, reported with the
        commands), apply the commands that reached world and integrate to the next tick."""
        events = self.take_law_faults(law_faults) if law_faults else []
        commands, self.notes, stale = self.input.apply(self.tick, self.world.time, received,
                                                       self.parked)
        self.metrics.applied(self.world.step(commands))
        return events + [("stale", e) for e in stale]


class TickIO(Protocol):
    """How a lockstep talks to its controllers (the bus, or direct calls)."""

    def event(self, kind: str, body: dict[str, Any]) -> None:
        """Announce an event of the current tick (``start``, ``join``, ..., ``done``)."""

    def publish(self, lockstep: Lockstep) -> None:
        """Send every robot's pose of the current tick, then the clock."""

    def collect(self, tick: int) -> Mapping[str, Command]:
        """The commands for ``tick`` that reached world, by robot."""

    def law_faults(self) -> Mapping[str, Mapping[str, str]]:
        """The law faults (robot -> {"law", "reason"}) the controllers reported with the
        commands collected since the last call."""

    def after_step(self, lockstep: Lockstep) -> None:
        """The world has moved to the next tick (pacing, progress)."""

    def snapshot(self, lockstep: Lockstep) -> None:
        """Put world's snapshot of the tick beginning now (:meth:`Lockstep.snapshot`)."""


def open_tick(lockstep: Lockstep, io: TickIO) -> Ending | None:
    """The first half of the current tick k: world's snapshot if k is a snapshot tick,
    its events, its poses and clock out, its errors measured; how the run ends if it
    ends at k (None: it goes on)."""
    if lockstep.snapshot_due():
        io.snapshot(lockstep)
    for kind, body in lockstep.begin_tick():
        io.event(kind, body)
    io.publish(lockstep)
    lockstep.measure()
    return lockstep.ending()


def close_tick(lockstep: Lockstep, io: TickIO) -> None:
    """The second half of tick k: the commands for k collected, applied, and the world
    integrated to k + 1."""
    received = io.collect(lockstep.tick)
    for kind, body in lockstep.step(received, io.law_faults()):
        io.event(kind, body)
    io.after_step(lockstep)


def run_lockstep(lockstep: Lockstep, io: TickIO) -> Ending:
    """The tick sequence (see the module docstring), from ``start`` to ``done``: every
    tick :func:`open_tick` then :func:`close_tick`, until one opens on the run's end.
    A caller that steps on its own (an RL environment: the commands come in between)
    calls the same two, with ``start`` and ``done`` as here. A restored lockstep goes
    on from its tick, without a ``start``."""
    if lockstep.restored_at is None:
        io.event("start", {"robots": list(lockstep.world.poses)})
    while (ending := open_tick(lockstep, io)) is None:
        close_tick(lockstep, io)
    io.event("done", lockstep.done_payload(ending))
    return ending
