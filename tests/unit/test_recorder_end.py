"""When the recorder has the whole run: on world's last ``cmds`` (the integration
runs end so), else, world gone, a quiet bus; and the order it reads its channels in."""

from __future__ import annotations

import time
from types import SimpleNamespace

from swarm.bus.codec import cmds_msg, event_msg, poses_msg
from swarm.bus.keys import Keys
from swarm.nodes.recorder import (
    QUIET_S,
    STOP_DRAIN_S,
    STOP_QUIET_S,
    WORLD_GONE_S,
    RunEnd,
    Streams,
    stopped_logging,
    world_gone,
)


def test_without_worlds_last_relay_world_gone_and_a_quiet_bus_end_it():
    now = time.monotonic()
    end = RunEnd(now)
    assert not end.complete(True, quiet_since=now)
    assert end.complete(True, quiet_since=now - 2 * QUIET_S)
    assert not end.complete(False, quiet_since=now - 2 * QUIET_S)
    assert RunEnd(now - WORLD_GONE_S - 1).complete(False, quiet_since=now)


def test_asked_to_stop_it_logs_what_comes_until_quiet_or_its_time_is_up():
    """A recorder behind the run logs what it holds and what is on its way before it
    stops (the parked joiner's leave event had been lost so)."""
    now = time.monotonic()
    assert not stopped_logging(True, asked_at=now, quiet_since=now)  # not quiet long
    assert not stopped_logging(False, asked_at=now, quiet_since=now - 2 * STOP_QUIET_S)
    assert stopped_logging(True, asked_at=now, quiet_since=now - 2 * STOP_QUIET_S)
    assert stopped_logging(False, asked_at=now - STOP_DRAIN_S - 0.1, quiet_since=now)


def test_a_world_token_never_seen_does_not_count_as_gone():
    node = FakeNode()
    gone = world_gone(node)
    node.tokens("swarm/r/alive/world/world", False)
    assert not gone.is_set()
    node.tokens("swarm/r/alive/world/world", True)
    assert not gone.is_set()
    node.tokens("swarm/r/alive/world/world", False)
    assert gone.is_set()


class Channel:
    """A FIFO channel of zenoh's, as the recorder reads it."""

    def __init__(self, *payloads: tuple[str, bytes]) -> None:
        self.items = list(payloads)

    def try_recv(self):
        if not self.items:
            return None
        key, data = self.items.pop(0)
        return SimpleNamespace(key_expr=key, payload=SimpleNamespace(to_bytes=lambda: data))


class FakeNode:
    def __init__(self) -> None:
        self.keys = Keys("r")
        self.rejected: list[str] = []
        self.channels: dict[str, Channel] = {}

    def channel(self, key: str) -> Channel:
        return self.channels.setdefault(key, Channel())

    def reject(self, exc) -> None:
        self.rejected.append(str(exc))

    def on_liveliness(self, key: str, callback) -> None:
        self.tokens = callback

    def on_message(self, key: str, callback) -> None:
        self.messages = callback


def poses(tick: int) -> tuple[str, bytes]:
    return "swarm/r/poses", poses_msg(tick, tick * 0.05, {"leader": (0.0, 0.0, 0.0)}, {})


def cmds(tick: int) -> tuple[str, bytes]:
    return "swarm/r/cmds", cmds_msg(tick, tick * 0.05, [])


def event(kind: str, tick: int) -> tuple[str, bytes]:
    return f"swarm/r/event/{kind}", event_msg(tick * 0.05, tick, {"robot": "j1", "d": 1.0,
                                                                  "phi": 0.0})


def test_an_event_comes_before_the_lockstep_messages_of_its_tick_and_poses_before_cmds():
    """World puts a tick's events, then its ``poses``, then its ``cmds`` (the commands
    taken in since the last): read from three channels, in that order again."""
    node = FakeNode()
    streams = Streams(node)
    node.channels["swarm/r/poses"].items += [poses(9), poses(10), ("swarm/r/poses", b"\xc1"),
                                             poses(11)]
    node.channels["swarm/r/cmds"].items += [cmds(9), cmds(10), cmds(11), cmds(11)]
    node.channels["swarm/r/event/*"].items += [event("join", 10), event("collision", 11)]
    order = []
    while (item := streams.next()) is not None:
        order.append((item[0].rsplit("/", 1)[-1], item[2].tick))
    assert order == [("poses", 9), ("cmds", 9), ("join", 10), ("poses", 10), ("cmds", 10),
                     ("collision", 11), ("poses", 11), ("cmds", 11), ("cmds", 11)]
    assert node.rejected and node.rejected[0].startswith("poses: payload")  # counted, skipped
    assert "swarm/r/*" not in node.channels and "swarm/r/clock" not in node.channels


def test_an_event_with_nothing_of_the_lockstep_in_comes_at_once():
    node = FakeNode()
    streams = Streams(node)
    node.channels["swarm/r/event/*"].items.append(event("leave", 50))
    assert streams.next()[2].kind == "leave"
    assert streams.next() is None
