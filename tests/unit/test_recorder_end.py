"""When the recorder has the whole run: on world's last ``cmds`` (the integration
runs end so), else, world gone, a quiet bus; and what its inbox keeps."""

from __future__ import annotations

import threading
import time

from swarm.bus.keys import Keys
from swarm.nodes.recorder import QUIET_S, WORLD_GONE_S, Inbox, Presence, RunEnd, logged_keys


def presence(*controllers: str, world: str = "gone") -> Presence:
    p = Presence()
    for robot in controllers:
        p.update("leader" if robot == "leader" else "follower", robot, True)
    if world in ("up", "gone"):
        p.update("world", "world", True)
    if world == "gone":
        p.update("world", "world", False)
    return p


def test_without_worlds_last_relay_world_gone_and_a_quiet_bus_end_it():
    now = time.monotonic()
    end = RunEnd(now)
    assert not end.complete(presence(world="gone"), quiet_since=now)
    assert end.complete(presence(world="gone"), quiet_since=now - 2 * QUIET_S)
    assert not end.complete(presence(world="up"), quiet_since=now - 2 * QUIET_S)


def test_a_world_token_never_seen_does_not_count_as_gone_but_the_cap_ends_it():
    now = time.monotonic()
    assert not presence(world="never").world_gone
    assert not RunEnd(now).complete(presence(world="never"), quiet_since=now - 2 * QUIET_S)
    assert RunEnd(now - WORLD_GONE_S - 1).complete(presence(world="never"), quiet_since=now)


def test_presence_tracks_controllers_only():
    p = presence("leader", "f1", world="up")
    p.update("recorder", "recorder", True)
    p.update("follower", "f1", False)
    assert p.controllers() == {"leader"}


def test_the_inbox_keeps_the_order_and_a_full_one_holds_the_sender_until_closed():
    inbox = Inbox(capacity=2)
    inbox.put("a", b"1")
    inbox.put("b", b"2")
    sender = threading.Thread(target=inbox.put, args=("c", b"3"))
    sender.start()
    sender.join(0.3)
    assert sender.is_alive()  # full: the sender waits (back-pressure), nothing dropped
    assert inbox.get(0.1) == ("a", b"1")
    sender.join(2.0)
    assert not sender.is_alive()
    assert [inbox.get(0.1), inbox.get(0.1), inbox.get(0.01)] == [("b", b"2"), ("c", b"3"), None]
    inbox.put("d", b"4")
    inbox.put("e", b"5")
    late = threading.Thread(target=inbox.put, args=("f", b"6"))
    late.start()
    inbox.close()  # the recorder has ended: a waiting sender gives up
    late.join(2.0)
    assert not late.is_alive()


def test_the_recorder_hears_no_controllers_commands():
    keys = Keys("r")
    subscribed = logged_keys(keys)
    assert "swarm/r/*" in subscribed and keys.event("*") in subscribed
    assert not any(k in (keys.all, keys.cmd("*")) for k in subscribed)
