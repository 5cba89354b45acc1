"""The launcher's view reads world's clock from a ring of one: the newest clock is
shown, one it overwrote is never read, a bad one it reads is counted and not shown,
and nothing is read twice. How often the launcher looks for ended children, and how
much it reads between two looks."""

from __future__ import annotations

import time
from types import SimpleNamespace

import pytest
import zenoh

from swarm.bus.codec import clock_msg, event_msg
from swarm.bus.session import open_session
from swarm.config import load_config, to_scenario
from swarm.runner.distributed import DRAIN_MAX, EAGER_S, JUDGE_S, Launcher, read_newest_clock
from swarm.runner.liveview import LiveView
from tests.conftest import CONFIGS
from tests.tiers import liveness_s

KEY = "swarm/test/clock"
BAD = b"\x93not a clock"


def read_until(ring: object, view: LiveView, rejects: dict[str, int], done: object) -> None:
    """Read the ring until ``done()`` holds; fails after 5 s."""
    deadline = time.monotonic() + liveness_s(5.0)
    while not done():  # type: ignore[operator]
        assert time.monotonic() < deadline, "the clock never reached the ring"
        read_newest_clock(ring, view, rejects)
        time.sleep(0.005)


def exp7_view() -> LiveView:
    return LiveView("exp7", to_scenario(load_config(CONFIGS / "exp7.toml")), "r1")


@pytest.mark.integration
def test_the_view_shows_the_newest_clock_and_counts_a_bad_one_it_reads() -> None:
    view = exp7_view()
    poses = dict(view.world.poses)
    moved = {r: (p[0] + 1.0, p[1], p[2]) for r, p in poses.items()}
    rejects: dict[str, int] = {}
    with open_session("peer", listen=[]) as session:  # no link: this session only
        ring = session.declare_subscriber(KEY, zenoh.handlers.RingChannel(1))
        # zenoh 1.x hands a put to a subscriber of the same session before the put
        # returns (2,000 puts of 2,000 were in the ring at once): both are in before
        # the first read, so the bad one is overwritten, never read
        session.put(KEY, BAD)
        session.put(KEY, clock_msg(4, 0.20, moved))
        read_until(ring, view, rejects, lambda: view.tick == 4)
        assert view.t == 0.20 and view.first_tick_wall is not None
        assert view.world.poses["leader"][0] == moved["leader"][0]
        assert rejects == {}  # the bad clock was overwritten before anyone read it

        session.put(KEY, BAD)
        read_until(ring, view, rejects, lambda: rejects)
        assert rejects == {"lockstep/view": 1}
        assert view.tick == 4 and view.world.poses["leader"][0] == moved["leader"][0]

        read_newest_clock(ring, view, rejects)  # nothing new: nothing changes
        assert view.tick == 4 and rejects == {"lockstep/view": 1}


def exp7_launcher() -> Launcher:
    """A launcher with what its pump needs to read messages and time its looks (no
    run, bus or children)."""
    return Launcher(SimpleNamespace(run_id="r1"), None, None, exp7_view())  # type: ignore[arg-type]


def test_the_launcher_looks_for_ended_children_sooner_once_a_token_goes() -> None:
    launcher = exp7_launcher()
    launcher.looked_at = time.monotonic()
    assert launcher.next_look() - launcher.looked_at == pytest.approx(JUDGE_S)
    launcher.handle("swarm/r1/event/collision", event_msg(1.0, 20, {"a": "f1", "b": "f2"}))
    assert launcher.next_look() - launcher.looked_at == pytest.approx(JUDGE_S)  # nobody went
    launcher.handle("swarm/r1/event/leave", event_msg(1.0, 20, {"robot": "f2"}))
    assert launcher.next_look() - launcher.looked_at == pytest.approx(EAGER_S)
    launcher.eager_until = time.monotonic()  # EAGER_FOR_S later
    assert launcher.next_look() - launcher.looked_at == pytest.approx(JUDGE_S)


def test_a_flood_of_messages_is_read_at_most_drain_max_at_a_time() -> None:
    launcher = exp7_launcher()
    for _ in range(2 * DRAIN_MAX + 500):
        launcher.inbox.put(("swarm/r1/nothing", b""))
    launcher.drain(0.0)
    assert launcher.inbox.qsize() == DRAIN_MAX + 499  # the first, then DRAIN_MAX more
    launcher.drain(0.0)
    launcher.drain(0.0)
    assert launcher.inbox.empty()
