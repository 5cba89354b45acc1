"""One episode: the run's lockstep, with every follower's law an agent's action.

An :class:`Episode` is the in-process run (:mod:`swarm.runner.inprocess`) cut at the
point where the followers' commands are due: it calls the lockstep's two halves
(:func:`~swarm.model.lockstep.open_tick`, :func:`~swarm.model.lockstep.close_tick`)
itself, as :func:`~swarm.model.lockstep.run_lockstep` does, and between them
the agents act. Everything else is the run's, through the same code:

- the leader is driven by its own controller behind its link;
- each follower's controller receives world's poses over its faulty link
  (``[faults]``) with the pose noise on them (``[noise]``), and its law driver
  builds the :class:`Observation` a law would get;
- the agent's action is that law's answer: the driver checks it (not two finite
  numbers: a law fault, the robot parked), the command goes back over the link
  (the zero-order hold, staleness), and world clamps it to the limits, adds the
  actuator noise and the wheel model.

A follower that has seen nothing yet (latency) sends (0, 0), as its controller
would; one missing from the actions sends nothing (world holds its last command).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from swarm.model.controllers import Command
from swarm.model.laws.contract import Observation
from swarm.model.laws.driver import LawDriver
from swarm.model.lockstep import Ending, Event, Lockstep, close_tick, open_tick
from swarm.model.runtime import ObservingController, law_context, leader_observer
from swarm.model.scenario import Scenario

#: The law name an agent's faults carry (``law_fault``).
AGENT_LAW = "agent"


class _Seat:
    """An agent's follower law: its command is the action the agent gave."""

    __slots__ = ("action",)

    def __init__(self) -> None:
        self.action: Command = (0.0, 0.0)

    def command(self, obs: Observation) -> Command:
        return self.action


class Episode:
    """The lockstep of ``scenario`` under run seed ``seed``, its followers ``agents``
    driven by actions (module docstring); a :class:`~swarm.model.lockstep.TickIO`."""

    def __init__(self, scenario: Scenario, path: list[tuple[float, float]], seed: int,
                 agents: list[str]) -> None:
        self.lockstep = Lockstep(scenario, seed)
        self.leader = leader_observer(scenario, path, seed)
        self.seats: dict[str, _Seat] = {}
        self.drivers: dict[str, LawDriver] = {}
        self.controllers: dict[str, ObservingController] = {}
        for robot in agents:
            slot = scenario.slot_of(robot)
            assert slot is not None, robot  # an agent is a follower of the scenario
            seat = self.seats[robot] = _Seat()
            driver = LawDriver(seat, AGENT_LAW, law_context(scenario, robot, slot),
                               scenario.tick_deadline_s)
            self.drivers[robot] = driver
            self.controllers[robot] = ObservingController(scenario.faults, robot, driver,
                                                          seed, scenario.noise, driver)
        #: each agent's observation of the tick open now (None: it has seen nothing)
        self.observed: dict[str, Observation | None] = {}
        self.finished: set[str] = set()
        self.events: list[Event] = []  # since the last step began
        self.done: dict[str, Any] = {}
        self.received: dict[str, Command] = {}
        self.faults: dict[str, dict[str, str]] = {}
        self.event("start", {"robots": list(self.lockstep.world.poses)})
        self.ending = self._open()

    # -- TickIO --------------------------------------------------------------------
    def event(self, kind: str, body: dict[str, Any]) -> None:
        """An event of the tick (kept for the step's rewards and infos)."""
        if kind == "done":
            self.done = body
        else:
            self.events.append((kind, body))

    def publish(self, lockstep: Lockstep) -> None:
        """The leader commands; every agent's controller senses (its observation)."""
        w = lockstep.world
        tick, t = w.tick, w.time
        seen = dict(w.poses)
        self.received, self.faults = {}, {}
        self.received["leader"], _ = self.leader.step(tick, t, seen)
        self.observed = {}
        for robot, c in self.controllers.items():
            if robot not in seen or robot in self.finished:
                continue
            obs_tick, sensed, _info = c.sense(tick, t, seen)
            self.observed[robot] = None if sensed is None else \
                self.drivers[robot].observe(tick, t, obs_tick, sensed)

    def collect(self, tick: int) -> Mapping[str, Command]:
        """The leader's command and the agents'."""
        return self.received

    def law_faults(self) -> Mapping[str, Mapping[str, str]]:
        """The agents whose action was no command (their robots are parked)."""
        return self.faults

    def after_step(self, lockstep: Lockstep) -> None:
        """Nothing: an episode is not paced."""

    def snapshot(self, lockstep: Lockstep) -> None:
        """Nothing: an episode keeps no log (its snapshots would be for a fork of one)."""

    # -- stepping ------------------------------------------------------------------
    def _open(self) -> Ending | None:
        ending = open_tick(self.lockstep, self)
        if ending is not None:
            self.event("done", self.lockstep.done_payload(ending))
        return ending

    def advance(self, actions: Mapping[str, Command]) -> Ending | None:
        """The agents' ``actions`` for the tick open now; then the world moves to the
        next tick, which is opened: how the episode ends there (None: it goes on)."""
        if self.ending is not None:
            raise RuntimeError("the episode is over: reset it")
        self.events = []  # this step's: its law faults and stale commands, the next tick's
        for robot, obs in self.observed.items():
            if obs is None:  # nothing seen yet: its controller sends (0, 0)
                self.received[robot] = (0.0, 0.0)
                continue
            action = actions.get(robot)
            if action is None:
                continue
            driver = self.drivers[robot]
            self.seats[robot].action = action
            self.received[robot] = driver.act(obs)
            if driver.fault is not None:
                self.faults[robot] = driver.fault
        close_tick(self.lockstep, self)
        self.ending = self._open()
        return self.ending

    def finish(self, robot: str) -> None:
        """Agent ``robot`` is done (it hit something): its robot holds still for the
        rest of the episode, an obstacle for the others (parked)."""
        self.finished.add(robot)
        self.lockstep.park(robot)
