"""The recorder's wait at the run's end for the controllers' snapshots of the last
snapshot tick (they reach it by the router, not through world: one was lost once)."""

from __future__ import annotations

from swarm.bus.messages import StatePart
from swarm.nodes.recorder import SnapshotWatch


def part(owner: str, tick: int, k: int = 0, of: int = 1) -> StatePart:
    return StatePart(owner, tick, tick * 0.05, k, of, b"x")


def test_a_controller_that_snapshots_and_answered_the_tick_is_awaited():
    w = SnapshotWatch()
    for owner in ("world", "leader", "f1"):
        w.logged(part(owner, 220))
    w.logged(part("world", 240))
    for robot in ("leader", "f1", "ext"):  # ext: a foreign follower, it puts none
        w.answered(robot, 240)
    assert w.missing() == {"leader", "f1"}
    w.logged(part("f1", 240, 0, 2))
    assert w.missing() == {"leader", "f1"}  # not whole yet
    w.logged(part("f1", 240, 1, 2))
    w.logged(part("leader", 240))
    assert w.missing() == set()


def test_only_the_latest_snapshot_tick_counts_and_a_parked_robot_is_not_awaited():
    w = SnapshotWatch()
    w.logged(part("world", 0))
    w.logged(part("f1", 0))
    w.logged(part("f2", 0))
    w.logged(part("world", 20))
    w.answered("f1", 20)  # f2 parked: world took no command of it
    w.answered("f2", 19)
    assert w.missing() == {"f1"}
    w.logged(part("world", 40))  # a newer tick: the older one is no longer waited for
    assert w.missing() == set()


def test_a_controllers_snapshot_logged_before_worlds_of_the_same_tick_counts():
    """They come by different links: f1's of tick 40 may be logged before world's (a
    suite run: the recorder then waited 10 s for a snapshot it had, and was stopped)."""
    w = SnapshotWatch()
    w.logged(part("world", 20))
    w.logged(part("f1", 20))
    w.logged(part("f1", 40))  # before world's of 40
    w.logged(part("world", 40))
    w.answered("f1", 40)
    assert w.missing() == set()
