"""The fault layer wrapped round the controllers and world's command input.

Both the distributed nodes and the in-process run use these two classes, so
both see the same network, message for message.

- :class:`ObservingController`: a controller receives world's poses of tick k
  over the link ``world-><robot>``; it acts on the newest poses that have
  arrived by t_k (none yet: it commands (0, 0)).
- :class:`CommandInbox`: world receives a controller's command of tick k over
  ``<robot>->world`` and applies the newest command that has arrived by t_k
  (zero-order hold), unless that command was sent more than ``staleness_s``
  ago: then the robot stops.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any, Protocol

from swarm.model.controllers import Command, make_leader
from swarm.model.faults import Delivery, FaultPlan, FaultyLink, NewestValue
from swarm.model.kinematics import Pose
from swarm.model.laws.contract import LawContext
from swarm.model.laws.driver import LawDriver
from swarm.model.laws.registry import build_law
from swarm.model.noise import NoiseSpec, observe
from swarm.model.scenario import LawSpec, Scenario, Slot
from swarm.model.snapshot import SNAPSHOT_VERSION, Fields, SnapshotError, check_version, number
from swarm.model.tables import CommandDict

#: Poses a snapshot refers to by their clock's tick: tick -> every robot's pose then.
PosesOf = Callable[[int], Mapping[str, Pose]]

#: A controller's law: (tick, its time s, the tick of the poses, every robot's pose
#: seen) -> (v m/s, ω rad/s).
Policy = Callable[[int, float, int, Mapping[str, Pose]], Command]


def leader_observer(sc: Scenario, path: list[tuple[float, float]], seed: int
                    ) -> ObservingController:
    """The leader's go-to-pose controller behind its simulated link."""
    leader = make_leader(sc, path)
    return ObservingController(sc.faults, "leader",
                               lambda _k, _t, _seen, poses: leader.command(poses["leader"]),
                               seed, sc.noise, keeps=leader)


def law_context(sc: Scenario, robot: str, slot: Slot) -> LawContext:
    """What follower ``robot`` of scenario ``sc``, holding ``slot``, knows before the run."""
    a = sc.apf
    formation = sc.formation
    if formation.get(robot) != slot:  # a follower joining by hand: its slot added
        formation = MappingProxyType({**formation, robot: slot})
    # else the scenario's own mapping, shared: a copy per follower was O(N²) at start-up
    # (22 s of the 30 s a 9,999-follower config took to check)
    return LawContext(robot, sc.dt_s, sc.map.robot_radius_m, sc.map, slot,
                      formation, sc.sensing_radius_m,
                      (a.v_max, a.omega_max), a.stop_tolerance,
                      a.align_tolerance_rad if a.align_heading else None, a)


def follower_driver(sc: Scenario, robot: str, slot: Slot | None = None,
                    law: LawSpec | None = None) -> LawDriver:
    """The law of follower ``robot`` (``law``, else the scenario's for it), built for its
    slot (``slot``, else the scenario's); a ``LawError`` if it cannot be had."""
    if slot is None:
        slot = sc.slot_of(robot)
        if slot is None:
            raise KeyError(f"{robot!r} is no follower of this scenario")
    spec = sc.law_of(robot) if law is None else law
    context = law_context(sc, robot, slot)
    return LawDriver(build_law(spec.name, robot, spec.params, context), spec.name, context,
                     sc.tick_deadline_s)


def follower_observer(sc: Scenario, robot: str, seed: int, slot: Slot | None = None,
                      law: LawSpec | None = None) -> ObservingController:
    """A follower's law behind its simulated link; ``slot`` (and ``law``) for one that
    joins by hand, else the scenario's (or a scheduled join's)."""
    driver = follower_driver(sc, robot, slot, law)
    return ObservingController(sc.faults, robot, driver, seed, sc.noise, driver)


def link_for(plan: FaultPlan, name: str, seed: int) -> FaultyLink:
    """The receiving side of simulated link ``name`` under the run's fault plan."""
    return FaultyLink(name, plan.link(name), seed)


#: The fields of a robot's note of a tick (what the network did to its command, and its
#: state): nothing else, so that written into its ``poses`` entry a note never stands
#: for the position it sits beside (``codec.poses_msg``).
NOTE_FIELDS = frozenset({"cmd_tick", "cmd_rx", "stale", "parked"})


class Stateful(Protocol):
    """What carries a controller's own state from tick to tick (its law, the leader's
    go-to-pose controller): a plain snapshot and its restore."""

    def snapshot(self) -> dict[str, Any]:
        """Its state, plain values only."""
        ...

    def restore(self, state: Fields) -> None:
        """Take up :meth:`snapshot`'s state again (each field checked)."""
        ...


def _poses_ref(_seq: int, _payload: Any) -> None:
    """A controller's inbox holds clocks' poses: a snapshot names them by their tick
    (the log holds every clock), not by value (a clock of every robot, per message)."""
    return None


class ObservingController:
    """A controller behind its ``world-><robot>`` link: it acts on what arrived.

    ``keeps``: what holds the policy's state across ticks (:meth:`snapshot`); a
    follower's is its ``law`` (a :class:`LawDriver`)."""

    def __init__(self, plan: FaultPlan, robot: str, policy: Policy, seed: int,
                 noise: NoiseSpec | None = None, law: LawDriver | None = None,
                 keeps: Stateful | None = None) -> None:
        self.robot = robot
        self.policy = policy
        self.law = law  # a follower's: its fault goes into every command from then on
        self.keeps: Stateful | None = keeps if keeps is not None else law
        self.seed = seed
        self.noise = noise if noise is not None and noise.observes else None
        self.inbox = NewestValue(link_for(plan, f"world->{robot}", seed))

    def snapshot(self) -> dict[str, Any]:
        """Its state before it handles its next clock: the link's (the clocks under way
        named by their tick), and its policy's."""
        return {"version": SNAPSHOT_VERSION, "robot": self.robot,
                "inbox": self.inbox.snapshot(_poses_ref),
                "policy": None if self.keeps is None else self.keeps.snapshot()}

    def restore(self, state: Mapping[str, Any], poses_of: PosesOf, before: int) -> None:
        """Take up :meth:`snapshot`'s state again, a snapshot of tick ``before`` (it was
        put before the clock of that tick was taken in: its link holds earlier clocks);
        ``poses_of(tick)``: the poses of the clock of that tick (the clocks its link
        held). A :class:`SnapshotError` names the first field that is wrong."""
        check_version(state, "state")
        f = Fields(state, "state")
        if f.text("robot") != self.robot:
            raise SnapshotError("state.robot", f"{f.text('robot')!r}, not {self.robot!r}")

        def unpack(seq: int, value: Any, field: str) -> Mapping[str, Pose]:
            if value is not None:
                raise SnapshotError(field, "a clock's poses are named by its tick, not given")
            try:
                return poses_of(seq)
            except KeyError:
                raise SnapshotError(field, f"refers to the clock of tick {seq}, which is "
                                    "not at hand") from None

        self.inbox.restore(f.sub("inbox"), unpack, before)
        policy = f.get("policy")
        if self.keeps is not None and policy is not None:
            self.keeps.restore(f.sub("policy"))

    def sense(self, tick: int, t: float, poses: Mapping[str, Pose]
              ) -> tuple[int, Mapping[str, Pose] | None, dict[str, Any]]:
        """World's poses of tick k sent over the link: (the tick of the newest poses
        arrived, or −1; those poses as its sensors give them, or None: none yet; what
        the network did, for the log)."""
        dropped, delay, latest = self.inbox.send_and_update(tick, t, poses, t)
        info: dict[str, Any] = {"obs_tick": -1 if latest is None else latest.seq}
        if dropped or delay:
            info["rx"] = {"dropped": dropped, "delay": delay}
        if latest is None:
            return -1, None, info
        poses = latest.payload
        if self.noise is not None:  # what its sensors give it, not the truth
            poses = observe(poses, self.robot, latest.seq, self.seed, self.noise)
        return latest.seq, poses, info

    def step(self, tick: int, t: float, poses: Mapping[str, Pose]
             ) -> tuple[Command, dict[str, Any]]:
        """The command of tick k (none arrived yet: (0, 0)), and what the network did
        (for the log)."""
        obs_tick, seen, info = self.sense(tick, t, poses)
        if seen is None:
            return (0.0, 0.0), info
        command = self.policy(tick, t, obs_tick, seen)
        if self.law is not None and self.law.fault is not None:
            info["law_fault"] = self.law.fault
        return command, info


class CommandInbox:
    """World's side of one ``<robot>->world`` link, with the zero-order hold."""

    def __init__(self, plan: FaultPlan, robot: str, seed: int) -> None:
        self.robot = robot
        self.staleness = plan.staleness_s
        self.inbox = NewestValue(link_for(plan, f"{robot}->world", seed))
        self.stale = False
        self.perfect = self.inbox.link.perfect

    def hold(self, latest: Delivery | None, now: float) -> tuple[Command, int, bool]:
        """The zero-order hold at sim time ``now`` (s) of ``latest``, the newest command
        arrived: (command, the tick it was computed for or −1, whether it is stale:
        sent more than ``staleness_s`` ago, and then the robot stops)."""
        if latest is None:
            return (0.0, 0.0), -1, False
        stale = now - latest.sent_t > self.staleness + 1e-9
        return (0.0, 0.0) if stale else latest.payload, latest.seq, stale

    def snapshot(self) -> dict[str, Any]:
        """The link's state (commands under way as ``[v, omega]``) and the stale flag."""
        return {"stale": self.stale,
                "inbox": self.inbox.snapshot(lambda _seq, cmd: [cmd[0], cmd[1]])}

    def restore(self, state: Fields, before: int) -> None:
        """Take up :meth:`snapshot`'s state again, a snapshot of tick ``before`` (every
        command in it was sent at an earlier tick)."""
        def unpack(_seq: int, value: Any, field: str) -> Command:
            if type(value) not in (list, tuple) or len(value) != 2:
                raise SnapshotError(field, "expected a command [v, omega]")
            return number(value[0], f"{field}[0]"), number(value[1], f"{field}[1]")

        self.stale = state.flag("stale")
        self.inbox.restore(state.sub("inbox"), unpack, before)


class WorldInput:
    """World's side of every ``<robot>->world`` link."""

    def __init__(self, plan: FaultPlan, robots: list[str], seed: int,
                 at_once: bool = True) -> None:
        """``at_once``: False takes every command in through its link and the hold, even
        a perfect link's (the reference of :meth:`apply`'s shortcuts, for tests)."""
        self.plan = plan
        self.seed = seed
        self.at_once = at_once
        self.inboxes: dict[str, CommandInbox] = {}
        self._perfect = at_once
        self._last_tick = -1  # the tick applied last
        #: the tick, time and commands of the last tick taken in at once, not yet held
        #: by each robot's inbox (until a tick needs them robot by robot)
        self._pending: tuple[int, float, Mapping[str, Command]] | None = None
        self._pending_ticks = 0  # the ticks taken in at once since the inboxes settled
        self._stale: set[str] = set()  # the robots whose command is stale now
        self._ids: list[str] = []
        for r in robots:
            self.add(r)

    def add(self, robot: str) -> None:
        """Open the command link of a robot that joined."""
        self._settle()
        inbox = self.inboxes.setdefault(robot, CommandInbox(self.plan, robot, self.seed))
        inbox.perfect = inbox.perfect and self.at_once
        self._perfect = self._perfect and inbox.perfect
        self._ids = list(self.inboxes)

    def snapshot(self) -> list[list[Any]]:
        """Every link, in world's order: ``[robot, its state]`` (the commands taken in at
        once settled first: each inbox holds what its link would)."""
        self._settle()
        return [[robot, inbox.snapshot()] for robot, inbox in self.inboxes.items()]

    def restore(self, rows: Fields, name: str, before: int) -> None:
        """The links of :meth:`snapshot` (array ``name`` of ``rows``), in their order, of
        a snapshot of tick ``before``."""
        self.inboxes = {}
        self._pending, self._pending_ticks = None, 0
        for i, (robot, row) in enumerate(rows.rows(name, 2)):
            inbox = CommandInbox(self.plan, robot, self.seed)
            inbox.restore(Fields(row[1], rows.place(name, i, 1)), before)
            inbox.perfect = inbox.perfect and self.at_once
            self.inboxes[robot] = inbox
        self._perfect = self.at_once and all(i.perfect for i in self.inboxes.values())
        self._stale = {r for r, i in self.inboxes.items() if i.stale}
        self._ids = list(self.inboxes)

    def apply(self, tick: int, t: float, received: Mapping[str, Command],
              parked: set[str] | frozenset[str] = frozenset()
              ) -> tuple[Mapping[str, Command], dict[str, dict[str, Any]],
                         list[dict[str, Any]]]:
        """Commands to integrate at tick k, the per-robot log annotations, stale events.

        A parked robot (its controller is gone) gets (0, 0) whatever it sent last.

        When every link is perfect, none is stale or parked and every robot's command of
        this tick came, each robot holds its command, noted ``cmd_tick`` k: taken in at
        once (at 10,000 robots, robot by robot was a fifth of a tick), what the links and
        the hold give. Otherwise robot by robot.
        """
        last, self._last_tick = self._last_tick, tick
        if self._perfect and not parked and not self._stale and tick > last:
            commands = self._every_command(received)
            if commands is not None:
                self._pending = (tick, t, commands)
                self._pending_ticks += 1
                fresh = {"cmd_tick": tick}  # (one note, shared)
                return commands, dict.fromkeys(self.inboxes, fresh), []
        self._settle()
        return self._apply_each(tick, t, received, parked)

    def _every_command(self, received: Mapping[str, Command]) -> Mapping[str, Command] | None:
        """Every robot's command of ``received``, in world's order (None: some robot's
        is missing); the in-process run's own, as it is (it holds exactly those)."""
        if isinstance(received, CommandDict) and received.arrays_for(self._ids) is not None:
            return received
        if self.inboxes.keys() <= received.keys():
            return {r: received[r] for r in self.inboxes}
        return None

    def _settle(self) -> None:
        """Each inbox takes in the commands taken in at once last (as its link would)."""
        if self._pending is None:
            return
        tick, t, received = self._pending
        count, self._pending, self._pending_ticks = self._pending_ticks, None, 0
        for robot, inbox in self.inboxes.items():
            newest = inbox.inbox.latest
            if robot in received and (newest is None or tick > newest.seq):
                inbox.inbox.latest = Delivery(tick, t, t, received[robot])
                inbox.inbox.link.took_at_once(count, t)  # every tick's went through it

    def _apply_each(self, tick: int, t: float, received: Mapping[str, Command],
                    parked: set[str] | frozenset[str]
                    ) -> tuple[dict[str, Command], dict[str, dict[str, Any]],
                               list[dict[str, Any]]]:
        """:meth:`apply`, robot by robot (a note's fields: :data:`NOTE_FIELDS`)."""
        commands: dict[str, Command] = {}
        notes: dict[str, dict[str, Any]] = {}
        events: list[dict[str, Any]] = []
        fresh = {"cmd_tick": tick}  # the note of a command of this tick held now (shared)
        for robot, inbox in self.inboxes.items():
            if robot in parked:
                commands[robot] = (0.0, 0.0)
                notes[robot] = {"parked": True}
                continue
            command = received.get(robot)
            if command is not None and inbox.perfect and not inbox.stale:
                # what the link's fast path and the hold give, without their calls (at
                # 10,000 robots they were a fifth of a tick): sent now, taken in now
                newest = inbox.inbox.latest
                if newest is None or tick > newest.seq:
                    inbox.inbox.latest = Delivery(tick, t, t, command)
                    commands[robot], notes[robot] = command, fresh
                    continue
            if command is not None:
                dropped, delay, latest = inbox.inbox.send_and_update(tick, t, command, t)
                note: dict[str, Any] = ({"cmd_rx": {"dropped": dropped, "delay": delay}}
                                        if dropped or delay else {})
            else:
                latest, note = inbox.inbox.update(t), {}
            commands[robot], cmd_tick, stale = inbox.hold(latest, t)
            note["cmd_tick"] = cmd_tick
            if stale:
                note["stale"] = True
            if stale != inbox.stale:
                inbox.stale = stale
                (self._stale.add if stale else self._stale.discard)(robot)
                events.append({"robot": robot, "stale": stale, "cmd_tick": cmd_tick})
            notes[robot] = note
        return commands, notes, events
