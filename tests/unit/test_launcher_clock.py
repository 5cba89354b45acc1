"""The launcher's view reads world's clock from a ring of one: the newest clock is
shown, one it overwrote is never read, a bad one it reads is counted and not shown,
and nothing is read twice."""

from __future__ import annotations

import time

import zenoh

from swarm.bus.codec import clock_msg
from swarm.bus.session import open_session
from swarm.config import load_config, to_scenario
from swarm.run.distributed import read_newest_clock
from swarm.run.liveview import LiveView
from tests.conftest import CONFIGS

KEY = "swarm/test/clock"
BAD = b"\x93not a clock"


def read_until(ring: object, view: LiveView, rejects: dict[str, int], done: object) -> None:
    """Read the ring until ``done()`` holds; fails after 5 s."""
    deadline = time.monotonic() + 5.0
    while not done():  # type: ignore[operator]
        assert time.monotonic() < deadline, "the clock never reached the ring"
        read_newest_clock(ring, view, rejects)
        time.sleep(0.005)


def test_the_view_shows_the_newest_clock_and_counts_a_bad_one_it_reads() -> None:
    sc = to_scenario(load_config(CONFIGS / "exp7.toml"))
    view = LiveView("exp7", sc, "test")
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
        assert rejects == {"clock": 1}
        assert view.tick == 4 and view.world.poses["leader"][0] == moved["leader"][0]

        read_newest_clock(ring, view, rejects)  # nothing new: nothing changes
        assert view.tick == 4 and rejects == {"clock": 1}
