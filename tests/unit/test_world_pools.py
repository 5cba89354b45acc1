"""World parks a pool's robots together (``WorldNode._liveliness``, ``_gone_with``): a
pool's tokens all go with its session, but each reaches world's loop on its own, and on
a loaded machine the second came a tick after the first (test_pools' killed pool: f3
parked at tick 21, f4 at tick 22). The first token gone now parks the whole pool."""

from __future__ import annotations

import types
from types import SimpleNamespace

from swarm.model.lockstep import Lockstep
from swarm.nodes.world import WorldNode


def lockstep(robots: list[str]) -> SimpleNamespace:
    """The part of the model's Lockstep that parking reads, with its own ``park``."""
    state = SimpleNamespace(world=SimpleNamespace(poses={r: (0.0, 0.0, 0.0) for r in robots}),
                            parked=set(), leader_lost_at=None)
    state.park = types.MethodType(Lockstep.park, state)
    return state


def world(pools: tuple[tuple[str, ...], ...] = ()) -> SimpleNamespace:
    """A WorldNode's token bookkeeping: the leader and f1..f4, every token up."""
    robots = ["leader", "f1", "f2", "f3", "f4"]
    events: list[tuple[str, str]] = []
    node = SimpleNamespace(
        live={"leader/leader", *(f"follower/{r}" for r in robots[1:])}, ended=False,
        stalled=set(), lockstep=lockstep(robots), events=events,
        pool_of={robot: pool for pool in pools for robot in pool},
        node=SimpleNamespace(reject=lambda exc: None))
    node._event = lambda kind, body: events.append((kind, body["robot"]))
    node._gone_with = types.MethodType(WorldNode._gone_with, node)
    node._liveliness = types.MethodType(WorldNode._liveliness, node)
    return node


def test_the_first_token_of_a_pool_to_go_parks_the_whole_pool():
    w = world(pools=(("f1", "f2"), ("f3", "f4")))
    w._liveliness(["follower", "f4"], False)
    assert w.events == [("leave", "f4"), ("leave", "f3")]  # at once, at one tick
    assert w.lockstep.parked == {"f3", "f4"}
    w._liveliness(["follower", "f3"], False)  # its own token, a moment later
    assert w.events == [("leave", "f4"), ("leave", "f3")]  # no second event
    assert "follower/f3" not in w.live and w.lockstep.parked == {"f3", "f4"}


def test_a_robot_of_its_own_process_is_parked_alone():
    w = world(pools=(("f3", "f4"),))
    w._liveliness(["follower", "f2"], False)
    assert w.events == [("leave", "f2")] and w.lockstep.parked == {"f2"}


def test_a_stalled_pool_mate_is_named_as_it_goes():
    """A robot the watchdog had parked (stalled) whose pool then goes: its leave is
    logged too, as for a robot of its own process whose token goes."""
    w = world(pools=(("f3", "f4"),))
    w.lockstep.park("f3")
    w.stalled.add("f3")
    w._liveliness(["follower", "f4"], False)
    assert w.events == [("leave", "f4"), ("leave", "f3")] and w.stalled == set()


def test_after_the_run_a_pool_that_leaves_parks_nothing():
    w = world(pools=(("f3", "f4"),))
    w.ended = True
    w._liveliness(["follower", "f3"], False)
    assert w.events == [] and w.lockstep.parked == set()
