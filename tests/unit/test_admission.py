"""World's rules for joins by hand (swarm.nodes.admission) and what a joiner that never
announced itself does to the run's outcome (swarm.model.lockstep)."""

from __future__ import annotations

from swarm.bus.security import RETURNED_DIR
from swarm.config import load_config, to_scenario
from swarm.model.formation import formation_slot
from swarm.model.joiners import JOINER_STALLS
from swarm.model.lockstep import Ending, Lockstep
from swarm.model.scenario import Slot
from swarm.nodes.admission import (
    ANONYMOUS,
    EVENTS_FIRST,
    MAX_EVENT_SOURCES,
    MAX_KEYS,
    SPAWN_BURST,
    Admission,
    Buckets,
    Coalescer,
    session_of,
)
from tests.conftest import CONFIGS


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_a_bucket_gives_a_burst_then_one_a_refill_and_keys_beyond_the_cap_share_one():
    clock = Clock()
    buckets = Buckets(3, 1.0, clock)
    assert [buckets.take("a") for _ in range(4)] == [True, True, True, False]
    assert buckets.take("b")  # a bucket of its own
    clock.now += 1.0
    assert buckets.take("a") and not buckets.take("a")
    crowded = Buckets(3, 1.0, clock)
    for n in range(MAX_KEYS):
        crowded.take(f"k{n}")
    assert [crowded.take(f"new{n}") for n in range(4)] == [True, True, True, False]


def test_a_full_table_forgets_the_buckets_that_filled_up_again():
    """A joiner asking once a second under a new session id each time fills the table;
    the buckets that have filled up again since make room for a new key, so another
    join keeps a bucket of its own (it had shared the overflow's with the flood)."""
    clock = Clock()
    buckets = Buckets(SPAWN_BURST, 1.0, clock)
    for n in range(MAX_KEYS + SPAWN_BURST):  # the flood goes on past the table's size
        assert buckets.take(f"session {n}")
        clock.now += 1.0 / MAX_KEYS
    assert [buckets.take("robot j2") for _ in range(SPAWN_BURST + 1)] == \
        [True] * SPAWN_BURST + [False]  # a bucket of its own, full
    crowded = Buckets(SPAWN_BURST, 1.0, Clock())  # no time passes: none fills up again
    for n in range(MAX_KEYS + SPAWN_BURST):
        crowded.take(f"session {n}")
    assert not crowded.take("robot j2")  # the overflow's, which the flood emptied


def test_a_joiner_that_stalls_too_often_is_given_up_and_a_robot_of_the_config_never():
    """Each stall holds the lockstep for sim.tick_deadline_s; a joiner that stalled and
    came back with one command each time made every tick last that long."""
    admission = Admission()
    admission.admitted("j1", "session a")
    joiners = admission.joiners
    assert [joiners.stalled("j1") for _ in range(JOINER_STALLS)] == \
        [False] * (JOINER_STALLS - 1) + [True]
    assert "j1" in joiners.given_up and joiners.stalled("j1")
    assert not any(joiners.stalled("f2") for _ in range(2 * JOINER_STALLS))
    assert joiners.given_up == {"j1"}
    assert joiners.given_up_reason("j1") == f"stalled {JOINER_STALLS} times: not driven again"


def test_refused_events_of_one_robot_are_coalesced_after_the_first_few():
    """5,703 refused spawn requests had made 5,703 events: after EVENTS_FIRST of one
    robot key, one a second goes out, standing for those held back."""
    clock = Clock()
    events = Coalescer(clock=clock)
    out = [events.offer("j1", "no") for _ in range(EVENTS_FIRST + 10)]
    assert out[:EVENTS_FIRST] == [("j1", 1)] * EVENTS_FIRST
    assert out[EVENTS_FIRST:] == [None] * 10
    assert events.offer("j2", "no") == ("j2", 1)  # another robot is told apart
    clock.now += 1.0
    assert events.offer("j1", "late") == ("j1", 11)
    events.offer("j1", "again")
    assert events.flush() == [("j1", "again", 1)] and events.flush() == []
    crowd = Coalescer(clock=clock)  # a flood under many names shares one budget
    out = [crowd.offer(f"x{n}", "no") for n in range(MAX_EVENT_SOURCES + 10)]
    assert sum(o is not None for o in out) == MAX_EVENT_SOURCES + EVENTS_FIRST


def test_one_robot_per_session_and_only_an_identity_handed_out(tmp_path):
    admission = Admission()
    me, other = session_of("ab12"), session_of("cd34")
    assert admission.refusal("j1", me) is None
    admission.admitted("j1", me)
    assert admission.refusal("j2", me) == "this session added j1 already: one robot per session"
    assert admission.refusal("j1", me) is None  # its own robot again (a rejoin)
    assert admission.refusal("j2", other) is None
    assert session_of("") == ANONYMOUS  # requests that say nothing share one session
    admission.free("j1")  # never announced: its session may add another
    assert admission.refusal("j2", me) is None
    issued = tmp_path / "issued"
    issued.mkdir()
    (issued / "j3").write_text("")
    strict = Admission(issued)
    assert strict.refusal("j3", me) is None
    assert strict.refusal("j4", me).startswith("identity 'j4' was not handed out")
    strict.admitted("j3", me)
    strict.free("j3")  # its identity may be handed out again, by name (swarm join --id)
    assert not (issued / "j3").exists()
    assert (tmp_path / RETURNED_DIR / "j3").exists()


def test_too_many_requests_for_a_robot_or_from_a_session_are_refused_unread():
    admission = Admission(buckets=Buckets(SPAWN_BURST, 1.0, Clock()))
    assert all(admission.too_often("j1") is None for _ in range(SPAWN_BURST))
    assert admission.too_often("j1").startswith("too many spawn requests for j1")
    assert all(admission.too_often(f"x{n}", "session s") is None for n in range(SPAWN_BURST))
    assert admission.too_often("x99", "session s").startswith(
        "too many spawn requests from this session")


def test_an_unannounced_joiner_is_parked_apart_and_fails_no_run():
    """The configured swarm converged, but a joiner that never announced itself (an
    attacker's squat) had made the run "converged, but parked: j1", exit 1. Now it is
    listed apart (parked_joiners) and the outcome is the configured swarm's; a robot
    of the config that is parked still fails the run."""
    sc = to_scenario(load_config(CONFIGS / "exp1.toml"))
    lockstep = Lockstep(sc, 0)
    lockstep.spawn("j1", (0.5, 0.5, 0.0), Slot(3.0, 0.0))
    lockstep.begin_tick()
    goal = sc.leader_goal
    lockstep.world.poses["leader"] = goal
    for f in sc.followers:  # every follower of the config in its slot: converged
        lockstep.world.poses[f.id] = (*formation_slot(goal, f.slot.d, f.slot.phi), goal[2])
    assert lockstep.park_joiner("j1")
    assert lockstep.ending() == Ending(True, "converged")
    done = lockstep.done_payload(Ending(True, "converged"))
    assert done["parked"] == [] and done["parked_joiners"] == ["j1"]
    lockstep.unpark("j1")  # it announced itself after all: a robot of the run now
    assert "parked_joiners" not in lockstep.done_payload(Ending(True, "converged"))
    lockstep.park_joiner("j1")
    lockstep.park("f1")
    assert lockstep.ending() == Ending(False, "converged, but parked: f1")


def test_a_request_made_under_a_mark_no_longer_the_identity_s_is_refused(tmp_path):
    """A world more than a join's wait behind its queue took the first join's request
    after that join had given j1 back and a ``swarm join --id j1`` had marked it: it
    recorded the newer mark as the first robot's, and freeing that robot unmarked the
    newer join's identity. The request says which mark it was made under."""
    secrets = tmp_path / "secrets"
    issued = secrets / "issued"
    issued.mkdir(parents=True)
    first, newer = "1001 100.000\n", "1002 105.000\n"
    (issued / "j1").write_text(newer)  # the first join's claim, given back, then --id's
    admission = Admission(issued)
    stale = admission.refusal("j1", session_of("ab12"), first)
    assert stale is not None and "under another mark than this request's" in stale
    assert admission.refusal("j1", session_of("cd34"), newer) is None
    assert admission.refusal("j1", session_of("cd34")) is None  # one that says no mark
    admission.admitted("j1", session_of("cd34"), mark=newer)
    assert admission.marks["j1"] == newer.encode()
    (issued / "j1").unlink()  # given up, not marked again: no mark is the request's
    assert "was not handed out" in (admission.refusal("j1", session_of("ef56"), first) or "")


def test_a_mark_still_being_written_is_kept_as_the_robot_s(tmp_path):
    """A request that says no mark, taken while a claim has made the file but not yet
    written it: world keeps the empty mark, so freeing that robot leaves the claim
    written since (recording none had it unmark whatever the file said then)."""
    issued = tmp_path / "secrets" / "issued"
    issued.mkdir(parents=True)
    (issued / "j1").write_bytes(b"")  # hand_out's O_EXCL create, before its write
    admission = Admission(issued)
    admission.admitted("j1", session_of("ab12"))
    (issued / "j1").write_text("1002 105.000\n")  # the claim's write
    admission.free("j1")
    assert (issued / "j1").read_text() == "1002 105.000\n"


def test_world_gives_back_only_the_mark_its_robot_was_added_under(tmp_path):
    """j1's joiner never announced itself, and its mark had been given back meanwhile;
    a ``swarm join --id j1`` has marked j1 since. World's give-back of the first robot
    leaves the newer mark alone: unmarking it had that join's spawn refused as not
    handed out."""
    from swarm.bus.security import hand_out

    secrets = tmp_path / "secrets"
    issued = secrets / "issued"
    issued.mkdir(parents=True)
    (issued / "j1").write_text("1001 100.000\n")  # the first join's claim
    admission = Admission(issued)
    admission.admitted("j1", session_of("ab12"))
    (issued / "j1").unlink()  # given back by that join
    (issued / "j1").write_text("1002 105.000\n")  # a swarm join --id j1 since
    admission.free("j1")  # the first robot: never announced
    assert (issued / "j1").read_text() == "1002 105.000\n"
    assert (secrets / RETURNED_DIR / "j1").exists()
    assert hand_out(secrets, "j1") is None  # still the newer join's
    admission.admitted("j1", session_of("cd34"))
    admission.free("j1")  # that one never announced itself either: its own mark goes
    assert not (issued / "j1").exists()
