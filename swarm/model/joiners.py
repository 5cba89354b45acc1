"""What world keeps of the robots added by hand (``swarm join``), for its snapshot.

A robot a spawn request added is no robot of the configured swarm, and world holds
it to rules of its own (docs/resilience.md): it may stall :data:`JOINER_STALLS`
times, then it is parked for good (given up on: not driven again this run). These
are world's state like its poses, so they are part of world's snapshot
(:meth:`~swarm.model.lockstep.Lockstep.snapshot`): a fork of a run goes on under
the rules its parent had reached (a robot given up on stays so, a joiner's stalls
stay counted). A run without hand joins keeps them empty.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from swarm.model.snapshot import Fields, SnapshotError, integer, string

#: How many times a robot added by hand may stall (no command within
#: ``sim.tick_deadline_s``): at its JOINER_STALLS-th stall it is parked for good, apart
#: (``parked_joiners``, as one that never announced itself). Each stall holds the
#: lockstep for the whole deadline, and a joiner that stalled, sent one command to be
#: driven again and stalled again made every tick wait that long (a review's finding).
#: A robot of the config is driven again after every stall: its process is the run's.
JOINER_STALLS = 3


@dataclass
class Joiners:
    """The robots added by hand, how often each stalled, and those given up on."""

    added: set[str] = field(default_factory=set)
    #: robot added by hand -> how many times it stalled (1 .. JOINER_STALLS)
    stalls: dict[str, int] = field(default_factory=dict)
    given_up: set[str] = field(default_factory=set)

    def stalled(self, robot: str) -> bool:
        """``robot`` stalled once more; True when it is a robot added by hand and that
        was its :data:`JOINER_STALLS`-th stall: it is not to be driven again."""
        if robot not in self.added:
            return False
        self.stalls[robot] = min(JOINER_STALLS, self.stalls.get(robot, 0) + 1)
        if self.stalls[robot] >= JOINER_STALLS:
            self.given_up.add(robot)
        return robot in self.given_up

    def given_up_reason(self, robot: str) -> str | None:
        """Why ``robot`` is not driven again (:meth:`stalled`), if it is not."""
        return f"stalled {self.stalls[robot]} times: not driven again" \
            if robot in self.given_up else None

    def snapshot(self) -> dict[str, Any]:
        """The three, as plain values in a fixed order."""
        return {"added": sorted(self.added),
                "stalls": [[r, n] for r, n in sorted(self.stalls.items())],
                "given_up": sorted(self.given_up)}

    def restore(self, f: Fields) -> None:
        """Take up :meth:`snapshot`'s state again; a :class:`SnapshotError` names a
        field that is wrong (a stall count out of 1 .. JOINER_STALLS, a robot stalled or
        given up on that was not added by hand, a given-up one with fewer stalls, one at
        the budget not given up on). :meth:`Lockstep.restored` holds them to the rest
        of world's snapshot."""
        added = {string(r, f.place("added", i)) for i, r in enumerate(f.seq("added"))}
        stalls: dict[str, int] = {}
        rows = f.rows("stalls", 2)
        for i, (r, row) in enumerate(rows):
            if r not in added:
                raise SnapshotError(f.place("stalls", i, 0), f"{r} was not added by hand")
            stalls[r] = integer(row[1], f.place("stalls", i, 1), 1, JOINER_STALLS)
        given_up = set()
        for i, r in enumerate(f.seq("given_up")):
            robot = string(r, f.place("given_up", i))
            if robot not in added:
                raise SnapshotError(f.place("given_up", i), f"{robot} was not added by hand")
            if stalls.get(robot, 0) < JOINER_STALLS:
                raise SnapshotError(f.place("given_up", i), f"{robot} did not stall "
                                    f"{JOINER_STALLS} times")
            given_up.add(robot)
        for i, (r, _row) in enumerate(rows):
            if stalls[r] == JOINER_STALLS and r not in given_up:  # (stalled() does both)
                raise SnapshotError(f.place("stalls", i, 1), f"{r} stalled {JOINER_STALLS} "
                                    "times but is not given up on")
        self.added, self.stalls, self.given_up = added, stalls, given_up
