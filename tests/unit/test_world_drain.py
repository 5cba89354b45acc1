"""What world waits for after ``done`` (``WorldNode._drain``): the answer to the final
clock of every robot it drives, whether that robot's token is still there or not. A
pool answers and leaves at once, and its tokens' end can reach world before its
commands (by the router; they by the direct link): world had counted only robots with a
token as owing, and a loaded suite's log lost a pool's final commands so."""

from __future__ import annotations

import types
from types import SimpleNamespace

from swarm.nodes.world import WorldNode

FINAL = 100


def world(live: set[str], cmds: dict[str, int], parked: set[str] = frozenset(),
          required_from: dict[str, int] | None = None) -> SimpleNamespace:
    """The part of a WorldNode its end's bookkeeping reads: robots f1..f4 and the leader."""
    robots = ["leader", "f1", "f2", "f3", "f4"]
    node = SimpleNamespace(
        world=SimpleNamespace(poses={r: (0.0, 0.0, 0.0) for r in robots}),
        live=live, tokens={}, required_from=required_from or {},
        lockstep=SimpleNamespace(parked=set(parked)),
        cmds={r: (tick, 0.0, 0.0) for r, tick in cmds.items()})
    node._driven = types.MethodType(WorldNode._driven, node)
    return node


def test_a_robot_whose_token_went_before_its_final_answer_still_owes_it():
    w = world(live={"leader/leader", "follower/f1"},  # f2..f4's pool has left
              cmds={"leader": FINAL, "f1": FINAL, "f2": FINAL, "f3": FINAL - 1,
                    "f4": FINAL - 1})
    assert WorldNode._owed_at_end(w, FINAL) == {"f3", "f4"}


def test_parked_robots_and_joiners_still_to_come_owe_nothing():
    w = world(live=set(), cmds={"leader": FINAL, "f1": FINAL - 1},
              parked={"f2"}, required_from={"f3": FINAL + 1, "f4": FINAL + 1})
    assert WorldNode._owed_at_end(w, FINAL) == {"f1"}
