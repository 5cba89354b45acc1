"""The launcher's view reads world's clock from a ring of one: the newest clock is
shown, one it overwrote is never read, a bad one it reads is counted and not shown,
and nothing is read twice. How often the launcher looks for ended children, and how
much it reads between two looks."""

from __future__ import annotations

import queue
import time
from types import SimpleNamespace

import pytest
import zenoh

from swarm.bus.codec import clock_msg, event_msg
from swarm.bus.session import open_session
from swarm.config import load_config, to_scenario
from swarm.runner.distributed import (
    DONE_LATE_S,
    DRAIN_MAX,
    EAGER_S,
    JUDGE_S,
    Launcher,
    read_newest_clock,
)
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


def test_a_done_that_does_not_come_after_worlds_outcome_is_not_waited_for(tmp_path) -> None:
    launcher = Launcher(SimpleNamespace(run_id="r1", out_dir=tmp_path), None, None,  # type: ignore[arg-type]
                        exp7_view())
    launcher.take_late_outcome(0.0)
    assert launcher.outcome_seen is None  # no outcome yet: nothing to wait on
    (tmp_path / "outcome.json").write_text('{"reason": "converged"}')
    launcher.inbox.put("swarm/r1/event/leave", event_msg(1.0, 20, {"robot": "f2"}))
    launcher.take_late_outcome(100.0)
    assert launcher.done is None and launcher.outcome_seen == 100.0  # done may be coming
    launcher.take_late_outcome(100.0 + DONE_LATE_S - 0.01)
    assert launcher.done is None
    launcher.take_late_outcome(100.0 + DONE_LATE_S)
    assert launcher.done == {"reason": "converged"}
    assert [e["kind"] for e in launcher.events] == ["leave"]  # what came before, read first
    assert any("done had not come" in n for n in launcher.view.notices)


def test_a_flood_of_messages_is_read_at_most_drain_max_at_a_time() -> None:
    launcher = exp7_launcher()
    for _ in range(2 * DRAIN_MAX + 500):
        launcher.inbox.put("swarm/r1/nothing", b"")
    launcher.drain(0.0)
    assert len(launcher.inbox) == DRAIN_MAX + 499  # the first, then DRAIN_MAX more
    launcher.drain(0.0)
    launcher.drain(0.0)
    assert len(launcher.inbox) == 0


def test_the_inbox_is_bounded_and_drops_the_oldest() -> None:
    """A flood of events grew the launcher's unbounded inbox from 88 to 674 MB: it now
    holds INBOX_ITEMS events and INBOX_BYTES of payload at most, the oldest dropped and
    counted."""
    from swarm.runner.inbox import Inbox
    inbox = Inbox(max_items=3, max_bytes=10)
    for n in range(5):
        inbox.put(f"k{n}", b"x")
    assert inbox.dropped == 2 and [inbox.get()[0] for _ in range(3)] == ["k2", "k3", "k4"]
    inbox.put("a", b"12345")
    inbox.put("b", b"123456")  # 11 bytes held: the oldest goes
    assert inbox.dropped == 3 and inbox.get() == ("b", b"123456")
    inbox.put("big", b"x" * 100)  # one over the bytes alone is kept: never starve
    assert inbox.get() == ("big", b"x" * 100)
    with pytest.raises(queue.Empty):
        inbox.get(0.01)


def test_events_of_one_kind_and_source_are_kept_up_to_a_limit_then_counted() -> None:
    from swarm.runner.distributed import EVENTS_PER_SOURCE
    launcher = exp7_launcher()
    for _ in range(EVENTS_PER_SOURCE + 40):
        launcher.handle("swarm/r1/event/refused",
                        event_msg(1.0, 20, {"robot": "j1", "reason": "no"}))
    launcher.handle("swarm/r1/event/refused", event_msg(1.0, 20, {"robot": "j2", "reason": ""}))
    launcher.handle("swarm/r1/event/leave", event_msg(1.0, 20, {"robot": "x" * 20_000}))
    kept = [(e["kind"], e["robot"]) for e in launcher.events]
    assert kept == [("refused", "j1")] * EVENTS_PER_SOURCE + [("refused", "j2")]
    assert [(c["event"], c["source"], c["count"]) for c in launcher.coalesced()] == \
        [("refused", "j1", 40)]
    assert launcher.own_rejects == {"event/leave": 1}  # over EVENT_MAX_BYTES


def test_only_the_runs_processes_are_summed_and_the_others_named_once() -> None:
    """A joiner identity that never announced itself reported 1 MB reports and
    2^63 refusals: they went into result.json as the run's. Now only the processes of
    the run count; another reporter is named, once; a report over the size limit is
    refused on arrival, and only the newest report of a node is read."""
    from swarm.bus.codec import encode
    launcher = exp7_launcher()
    launcher.swarm = SimpleNamespace(pids={"world": 1, "f1": 2})  # type: ignore[assignment]
    launcher.done = {"poses": {"leader": [0, 0, 0], "f1": [0, 0, 0], "j1": [0, 0, 0]},
                     "parked_joiners": ["j1"]}

    def report(node: str, n: int, pad: int = 0) -> SimpleNamespace:
        data = encode({"t": 1.0, "node": node, "totals": {"clock": n}, "reason": "x" * pad})
        return SimpleNamespace(key_expr=f"swarm/r1/rejected/{node}",
                               payload=SimpleNamespace(to_bytes=lambda: data))

    for n in range(1, 4):
        launcher.on_report(report("world", n))
    launcher.on_report(report("j1", 2**53))
    launcher.on_report(report("j9", 5))
    launcher.on_report(report("f1", 1, pad=200_000))  # 200 kB: refused as it comes
    rejected, unknown = launcher.run_rejections()
    assert rejected == {"world": {"clock": 3}, "launcher": {"rejected/f1": 1}}
    assert unknown == ["j1", "j9"]
