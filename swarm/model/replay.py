"""Replay one robot's controller on the observations it had, and compare its commands.

A controller's command of tick k is a function of what it observed and of its own
state, carried from its first tick: the poses of the tick ``obs_tick`` that its
``world-><robot>`` link delivered by t_k (every fault draw hashed from (seed, link,
tick), :mod:`swarm.model.faults`), seen through its sensors' noise (hashed from (seed,
robot, tick), :mod:`swarm.model.noise`), and its law's state (a swirl sign, a guide,
a leader's waypoint). So a run needs no snapshot to be replayed: the controller the
run built (:func:`replay_controller`: the same :mod:`swarm.model.runtime` pieces a
node and the in-process run build), handed the clock of every tick it was handed, in
order, computes what it computed then (:func:`replay`), and its fault layer drops
and delays those clocks as it did. :func:`compare` sets the commands it gives
against those a log holds, field by field, to the bit.

Replay is open loop: the poses are the run's, whatever the replayed commands are. A
replay with another law says what that law would have commanded from the same
observations, not where it would have taken the robot.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from swarm.model.controllers import Command
from swarm.model.kinematics import Pose
from swarm.model.runtime import ObservingController, follower_observer, leader_observer
from swarm.model.scenario import LawSpec, Scenario, Slot

#: A clock as a controller gets it: (tick, t s, every robot's pose of the tick).
Clock = tuple[int, float, Mapping[str, Pose]]
#: The fields of a command that :func:`compare` sets side by side, in the order shown.
FIELDS = ("v", "omega", "obs_tick", "rx", "law_fault")


@dataclass(frozen=True)
class Sent:
    """A command as a controller sent it for tick ``tick`` (sim time ``t`` s): ``v``
    (m/s), ``omega`` (rad/s), ``obs_tick`` (the tick of the poses it was computed from,
    −1: none had arrived; None: not said), ``rx`` (what the network did to them:
    (dropped, delay s), None: nothing), ``law_fault`` ((law, reason), None: none)."""

    tick: int
    t: float
    v: float
    omega: float
    obs_tick: int | None = None
    rx: tuple[bool, float] | None = None
    law_fault: tuple[str, str] | None = None


def sent_of(tick: int, t: float, command: Command, info: Mapping[str, Any]) -> Sent:
    """The :class:`Sent` of what :meth:`ObservingController.step` returned for ``tick``."""
    rx, fault = info.get("rx"), info.get("law_fault")
    return Sent(tick, t, command[0], command[1], info.get("obs_tick"),
                None if rx is None else (bool(rx["dropped"]), float(rx["delay"])),
                None if fault is None else (str(fault["law"]), str(fault["reason"])))


def replay_controller(sc: Scenario, robot: str, seed: int,
                      path: Sequence[tuple[float, float]], slot: Slot | None = None,
                      law: LawSpec | None = None) -> ObservingController:
    """The controller the run built for ``robot``: the leader's along ``path`` (the
    planner's waypoints, m), or a follower's with its law behind its link; ``slot`` for
    one that joined by hand, ``law`` instead of its own (a follower's only: ValueError
    for the leader; a law that cannot be had is a ``LawError``)."""
    if robot == "leader":
        if law is not None:
            raise ValueError("the leader runs no follower law")
        return leader_observer(sc, list(path), seed)
    return follower_observer(sc, robot, seed, slot, law)


def replay(controller: ObservingController, clocks: Iterable[Clock]) -> Iterator[Sent]:
    """The command of every clock that holds the controller's robot, in the clocks'
    order: what a node's loop does with them (:mod:`swarm.nodes.controller`)."""
    robot = controller.robot
    for tick, t, poses in clocks:
        if robot not in poses:
            continue  # not in the world (yet): a controller answers no such clock
        command, info = controller.step(tick, t, poses)
        yield sent_of(tick, t, command, info)


def _same(a: object, b: object) -> bool:
    """Equal to the bit: floats by their bits (−0.0 is not 0.0), tuples element-wise."""
    if isinstance(a, float) and isinstance(b, float):
        return a.hex() == b.hex() if math.isfinite(a) and math.isfinite(b) else repr(a) == repr(b)
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def differing_fields(logged: Sent, replayed: Sent) -> tuple[str, ...]:
    """The fields of :data:`FIELDS` in which two commands of one tick differ."""
    return tuple(f for f in FIELDS if not _same(getattr(logged, f), getattr(replayed, f)))


@dataclass(frozen=True)
class Mismatch:
    """The first tick at which the replayed command is not the logged one."""

    logged: Sent
    replayed: Sent
    fields: tuple[str, ...]

    @property
    def dv(self) -> float:
        """Replayed minus logged v (m/s)."""
        return self.replayed.v - self.logged.v

    @property
    def domega(self) -> float:
        """Replayed minus logged ω (rad/s)."""
        return self.replayed.omega - self.logged.omega


@dataclass
class Comparison:
    """Every logged command of one robot against its replay.

    ``compared``: ticks with both; ``differing``: of those, the ones that differ;
    ``first``: the first of them; ``max_dv``/``max_domega``: the largest |Δv| (m/s)
    and |Δω| (rad/s) with their ticks; ``unlogged``: ticks replayed with no command
    logged (the controller was gone, or the log ends mid-tick); ``unreplayed``: logged
    commands of ticks no clock gave the controller. ``pairs``: (logged, replayed) of
    every compared tick, in order (a figure's).
    """

    compared: int = 0
    differing: int = 0
    first: Mismatch | None = None
    max_dv: tuple[float, int] = (0.0, -1)
    max_domega: tuple[float, int] = (0.0, -1)
    unlogged: int = 0
    unreplayed: int = 0
    pairs: list[tuple[Sent, Sent]] = field(default_factory=list)

    @property
    def identical(self) -> bool:
        """Every logged command was replayed, and every one the same to the bit."""
        return self.compared > 0 and self.differing == 0 and self.unreplayed == 0

    def add(self, logged: Sent, replayed: Sent) -> None:
        """Set one tick's logged command against its replay."""
        self.compared += 1
        self.pairs.append((logged, replayed))
        fields = differing_fields(logged, replayed)
        if not fields:
            return
        self.differing += 1
        if self.first is None:
            self.first = Mismatch(logged, replayed, fields)
        dv, dw = abs(replayed.v - logged.v), abs(replayed.omega - logged.omega)
        if dv > self.max_dv[0]:
            self.max_dv = (dv, logged.tick)
        if dw > self.max_domega[0]:
            self.max_domega = (dw, logged.tick)


def compare(logged: Mapping[int, Sent], replayed: Iterable[Sent]) -> Comparison:
    """Each replayed command against the logged one of its tick (``logged``: by tick)."""
    out = Comparison()
    seen: set[int] = set()
    for mine in replayed:
        seen.add(mine.tick)
        theirs = logged.get(mine.tick)
        if theirs is None:
            out.unlogged += 1
        else:
            out.add(theirs, mine)
    out.unreplayed = sum(1 for tick in logged if tick not in seen)
    return out
