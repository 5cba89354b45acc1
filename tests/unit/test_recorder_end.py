"""When the recorder has the whole run: after ``done``, world gone and the final
clock answered by every controller that was there, else a quiet bus."""

from __future__ import annotations

import time

from swarm.nodes.recorder import QUIET_S, WORLD_GONE_S, Presence, RunEnd


def presence(*controllers: str, world: str = "gone") -> Presence:
    p = Presence()
    for robot in controllers:
        p.update("leader" if robot == "leader" else "follower", robot, True)
    if world in ("up", "gone"):
        p.update("world", "world", True)
    if world == "gone":
        p.update("world", "world", False)
    return p


def test_world_gone_and_every_final_answer_logged_ends_at_once():
    now = time.monotonic()
    end = RunEnd(100, now, frozenset({"leader", "f1"}))
    answers = {"leader": 100, "f1": 100}
    assert end.complete(presence(world="gone"), answers, quiet_since=now)
    assert not end.complete(presence(world="up"), answers, quiet_since=now)


def test_a_missing_final_answer_waits_for_a_quiet_bus():
    now = time.monotonic()
    end = RunEnd(100, now, frozenset({"leader", "f1"}))
    answers = {"leader": 100, "f1": 99}  # f1 has not answered the final clock
    assert not end.complete(presence(world="gone"), answers, quiet_since=now)
    assert end.complete(presence(world="gone"), answers, quiet_since=now - 2 * QUIET_S)


def test_a_world_token_never_seen_does_not_count_as_gone_but_the_cap_ends_it():
    now = time.monotonic()
    answers = {"leader": 5}
    assert not presence(world="never").world_gone
    assert not RunEnd(5, now, frozenset({"leader"})).complete(
        presence(world="never"), answers, quiet_since=now - 2 * QUIET_S)
    assert RunEnd(5, now - WORLD_GONE_S - 1, frozenset({"leader"})).complete(
        presence(world="never"), answers, quiet_since=now)


def test_presence_tracks_controllers_only():
    p = presence("leader", "f1", world="up")
    p.update("recorder", "recorder", True)
    p.update("follower", "f1", False)
    assert p.controllers() == {"leader"}
