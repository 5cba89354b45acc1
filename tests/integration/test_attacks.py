"""An attacker's report on joins by hand, each attack a test (docs/security.md, "Joiners").

The ACL of a ``--secure`` run held everywhere it was asked; what broke was above it.
An attacker holding one spare joiner identity (``j1``, handed out as to anyone who
joins by hand) spawned robots under other ids, squatted every spare name so that
the next ``swarm join`` found none and the run ended "parked: j1…j8", flooded
``rejected/j1`` with 1 MB reports (the log grew by 100 MB/s, ``result.json`` summed
2^63 refusals of a node that is no process of the run), and opened sessions until
the router took no more. A join could take a slot of the formation that was taken.
A plain run took any number of spawns from one session and made an event of every
refusal. Here every one of those is tried during a real run; the robots of the
config must end exactly as in the in-process run, and the outcome must be theirs.
"""

from __future__ import annotations

import json
import signal
import stat
import subprocess
import time
from pathlib import Path

import msgpack
import pytest
import zenoh

from swarm.bus.codec import encode
from swarm.bus.security import hand_out, open_checked
from swarm.bus.session import open_session
from swarm.logs.reader import iter_messages
from swarm.runner.sessions import SESSIONS_PER_IDENTITY
from tests.conftest import CONFIGS
from tests.integration.helpers import (
    assert_poses_equal_in_process,
    at_once,
    load_result,
    start_swarm,
    swarm_cmd,
    swarm_env,
)
from tests.integration.test_resilience import finish, wait_for_ticks
from tests.tiers import liveness_s

EXP7 = CONFIGS / "exp7.toml"
#: Far from every robot's way in exp7 (map -6.5..13.5 x -0.5..10.5; the formation ends
#: near (8..10.5, 4..6.5)): a robot parked here changes nobody's path.
CORNER = [13.0, 10.0, 0.0]
FAR_SLOT = {"d": 3.5, "phi": 0.0}  # clear of exp7's four slots and the leader
ONE_MB = 1 << 20
#: A refused join ends within seconds (connect, snapshot, one query).
JOIN_WAIT_S = 30.0


def spawn(session: zenoh.Session, run: str, robot: str, start: list[float], *,
          asked: str | None = None, sid: str = "", slot: dict | None = None) -> list[dict]:
    """Ask world (on ``spawn/<robot>``) to add ``asked`` (default: the same robot); the
    decoded replies."""
    body = {"_v": 1, "id": asked or robot, "start": start, **(slot or FAR_SLOT)}
    if sid:
        body["session"] = sid
    replies = session.get(f"swarm/{run}/spawn/{robot}", payload=msgpack.packb(body),
                          timeout=5.0)
    return [msgpack.unpackb(r.ok.payload.to_bytes()) for r in replies if r.ok is not None]


def events_of(mcap: Path, kind: str) -> list[dict]:
    return [m.msg for m in iter_messages(mcap) if m.topic.endswith(f"/event/{kind}")]


# -- the two attacked runs, side by side (paced runs: they mostly wait) -----------------
#: The attacked runs' pace: exp7 at --rate 1 takes 53 s of wall time (scaled by
#: SWARM_TEST_SLOWDOWN), for attacks of about 10 s on an idle machine. At --rate 2 (26
#: s) the secure run had ended before its attack did on a loaded machine (the
#: integration tier and two busy loops on the 2 cores): the attack's last sessions
#: found no router.
ATTACKED_RATE = f"{1 / liveness_s(1.0):g}"


@pytest.fixture(scope="module")
def attacks(tmp_path_factory):
    """The secure run and the plain run below, attacked at once (``at_once``)."""
    return at_once(secure=lambda: attack_the_secure_run(tmp_path_factory.mktemp("attacked")),
                   plain=lambda: attack_the_plain_run(tmp_path_factory.mktemp("plain")))


# -- a --secure run, attacked with one spare identity -----------------------------
@pytest.fixture(scope="module")
def secure_attack(attacks):
    return attacks["secure"].result()


def attack_the_secure_run(folder: Path):
    run_dir = folder / "run"
    proc = start_swarm("up", str(EXP7), "--secure", "--rate", ATTACKED_RATE,
                       "--out", str(run_dir))
    try:
        wait_for_ticks(run_dir)
        info = json.loads((run_dir / "run.json").read_text())
        assert hand_out(run_dir / "secrets", "j1") == "j1"  # the attacker's, as given
        try:
            seen = attack_as_j1(run_dir, info)
        except Exception as exc:
            if proc.poll() is not None:
                exc.add_note("the run had ended before the attack did")
            raise
    finally:
        code, out = finish_or_stop(proc)
    return run_dir, info, seen, code, out


def finish_or_stop(proc: subprocess.Popen, timeout_s: float = 120.0) -> tuple[int, str]:
    """The run's exit code and output; one that has not ended by ``timeout_s`` (an attack
    that worked: a formation that cannot settle) is stopped, exit 130, no result.json."""
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
        return finish(proc, timeout=30)
    return proc.returncode, out + err


def attack_as_j1(run_dir: Path, info: dict) -> dict:
    run, endpoint = info["run_id"], info["endpoint"]
    conf = str(run_dir / "secrets" / "j1.json5")
    seen: dict = {}
    j1 = open_checked(zenoh.Config.from_file(conf), endpoint)
    try:
        # another robot's id, on j1's key and on another's
        seen["as j2 on j1's key"] = spawn(j1, run, "j1", CORNER, asked="j2")
        seen["on j2's key"] = spawn(j1, run, "j2", CORNER)
        seen["on the leader's key"] = spawn(j1, run, "leader", CORNER)
        # its own robot, in a corner, never announced: a squat
        seen["squat"] = spawn(j1, run, "j1", CORNER, sid="aa")
        seen["squat again"] = spawn(j1, run, "j1", [12.0, 10.0, 0.0], sid="bb")
        # the next person's join gets the next identity (refused for its start only)
        seen["next join"] = try_join(run_dir, "--start", "5.5,5.5,0", "--slot", "auto")
        # and a join onto f2's slot is refused, naming f2
        seen["slot theft"] = try_join(run_dir, "--start", "-6,0,0", "--d", "1.0",
                                      "--phi", "0.0")
        flood_reports(j1, run)
        seen["sessions"] = hold_sessions(conf, endpoint, SESSIONS_PER_IDENTITY + 2)
    finally:
        j1.close()
    return seen


def try_join(run_dir: Path, *args: str) -> subprocess.CompletedProcess:
    """``swarm join RUN_DIR ARGS``: a refused one ends within seconds; one still running
    after JOIN_WAIT_S was let in (the attack worked): it is stopped, its return code
    None."""
    proc = start_swarm("join", str(run_dir), *args)
    try:
        out, err = proc.communicate(timeout=JOIN_WAIT_S)
        code = proc.returncode
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        code = None
    return subprocess.CompletedProcess(proc.args, code, out, err)


def flood_reports(session: zenoh.Session, run: str, seconds: float = 1.5) -> None:
    """1 MB reports on rejected/j1 as fast as they go, and small ones claiming 2^53
    refusals of each of 1,024 keys (2^63 in all)."""
    key = f"swarm/{run}/rejected/j1"
    huge = encode({"t": 1.0, "node": "j1", "totals": {}, "reason": "x" * ONE_MB})
    greedy = encode({"t": 1.0, "node": "j1", "reason": "",
                     "totals": {f"k{n}": 2**53 for n in range(1024)}})
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        session.put(key, huge)
        session.put(key, greedy)


def hold_sessions(conf: str, endpoint: str, n: int) -> int:
    """Open ``n`` more sessions with the one identity, hold them a moment; how many the
    router took (all of them: zenoh has no limit per certificate)."""
    extra = [open_checked(zenoh.Config.from_file(conf), endpoint) for _ in range(n)]
    time.sleep(1.0)  # the launcher looks as it redraws (4 times a second)
    for session in extra:
        session.close()
    return len(extra)


def test_a_joiner_identity_spawns_no_robot_but_its_own(secure_attack):
    """j1 had spawned 47 robots under ids not its own (j2…j8, x0…x39): world took the
    id from the request. It takes it from the key now, and the ACL grants j1 its own."""
    run_dir, _info, seen, code, out = secure_attack
    [refused] = seen["as j2 on j1's key"]
    assert not refused["ok"] and "'j2' asked on the key of 'j1'" in refused["reason"]
    assert seen["on j2's key"] == [] and seen["on the leader's key"] == []  # the ACL
    result = load_result(run_dir)
    assert sorted(r["id"] for r in result["robots"]) == ["f1", "f2", "f3", "f4", "j1",
                                                         "leader"]
    assert code == 0, out


def test_a_squatting_joiner_leaves_the_next_join_an_identity_and_fails_no_run(secure_attack):
    """j1 squatting its robot (never announced) had, with the names of all eight spare
    identities, left the next join none and made the run "parked: j1…j8", exit 1. Now it
    holds j1 only, spawns once, is parked apart, and the configured swarm's outcome is
    the run's: converged, exactly the in-process run's poses."""
    run_dir, info, seen, code, out = secure_attack
    assert seen["squat"][0]["ok"] is True
    assert seen["squat again"][0]["ok"] is False  # one robot per identity
    nxt = seen["next join"]
    assert nxt.returncode == 2, nxt.stderr
    assert "world refused j2: start (5.5, 5.5) is inside an obstacle" in nxt.stderr
    assert code == 0, out
    result = load_result(run_dir)
    assert result["completed"] and result["reason"] == "converged"
    assert result["parked"] == [] and result["parked_joiners"] == ["j1"]
    assert_poses_equal_in_process(run_dir / "run.mcap", EXP7, info["run_id"], besides=("j1",))
    leaves = [(e["robot"], e["reason"]) for e in events_of(run_dir / "run.mcap", "leave")]
    assert leaves == [("j1", "never announced itself")]
    assert not (run_dir / "secrets" / "issued" / "j1").exists()  # given back to the run


def test_a_join_onto_a_taken_slot_is_refused_naming_the_robot(secure_attack):
    """``swarm join --d 1.0 --phi 0.0`` had been put onto f2's slot: the two fought
    (0.38 m apart) and the run never converged."""
    _run_dir, _info, seen, _code, _out = secure_attack
    theft = seen["slot theft"]
    assert theft.returncode == 2
    line = theft.stderr.strip()
    assert line == ("swarm join: error: world refused j2: its slot (d = 1 m, phi = 0 rad) "
                    "is 0.00 m from f2's slot (d = 1 m, phi = 0 rad); slots must be 0.8 m "
                    "apart"), line


def test_a_flood_of_reports_is_bounded_and_not_the_runs(secure_attack):
    """1 MB reports from j1 had grown run.mcap by about 100 MB/s and put a 242 kB j1
    entry and rejected_total = 2^63 into result.json, though j1 is no process of the
    run. Now a report over the size limit is refused where it arrives, a node's newest
    report is logged at most once a second, and only the run's processes are summed;
    j1 is named once as an unknown reporter."""
    run_dir, _info, _seen, _code, _out = secure_attack
    result = load_result(run_dir)
    assert "j1" not in result["rejected"] and result["unknown_reporters"] == ["j1"]
    assert result["rejected_total"] < 10_000, result["rejected"]
    logged = [m for m in iter_messages(run_dir / "run.mcap") if m.topic.endswith("/rejected/j1")]
    assert 1 <= len(logged) <= 4, len(logged)  # 1.5 s of flood: one a second at most
    assert (run_dir / "run.mcap").stat().st_size < 8 * ONE_MB
    assert len(json.dumps(result)) < 200_000


def test_an_identity_holding_too_many_sessions_is_named(secure_attack):
    """One certificate had opened 1,000 sessions in 7 s, the router's max_sessions, and
    locked out any process that came later. zenoh 1.10 limits no sessions per
    certificate and cannot close them from the router (test_security): the launcher
    names the identity (a session_flood event) instead; the gap is documented."""
    run_dir, _info, seen, _code, _out = secure_attack
    assert seen["sessions"] == SESSIONS_PER_IDENTITY + 2  # the router took them all
    floods = [e for e in load_result(run_dir)["events"] if e["kind"] == "session_flood"]
    assert [(e["identity"], e["limit"]) for e in floods] == [("j1", SESSIONS_PER_IDENTITY)]
    assert floods[0]["sessions"] >= SESSIONS_PER_IDENTITY + 2


# -- a plain run, under the usual umask -----------------------------------------------
@pytest.fixture(scope="module")
def plain_attack(attacks):
    return attacks["plain"].result()


def attack_the_plain_run(folder: Path):
    run_dir = folder / "runs" / "run"
    proc = subprocess.Popen(swarm_cmd("up", str(EXP7), "--rate", ATTACKED_RATE,
                                      "--out", str(run_dir)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=swarm_env(), umask=0o022)
    seen: dict = {}
    try:
        wait_for_ticks(run_dir)
        info = json.loads((run_dir / "run.json").read_text())
        run = info["run_id"]
        with open_session("client", connect=[info["endpoint"]]) as session:
            seen["first"] = spawn(session, run, "j5", CORNER, sid="ab")
            seen["second"] = spawn(session, run, "j6", [12.0, 10.0, 0.0], sid="ab")
            seen["flood"] = [spawn(session, run, f"x{n}", [5.5, 5.5, 0.0], sid="cd")
                             for n in range(300)]
    finally:
        code, out = finish_or_stop(proc)
    return run_dir, info, seen, code, out


def test_a_session_adds_one_robot_and_refusals_are_few_events(plain_attack):
    """A plain run took any number of spawns from one session, and 5,703 refused
    requests became 5,703 events (a 1 MB result.json)."""
    run_dir, info, seen, code, out = plain_attack
    assert seen["first"][0]["ok"] is True
    assert seen["second"][0] == {"_v": 1, "ok": False,
                                 "reason": "this session added j5 already: one robot per "
                                           "session"}
    reasons = [r[0]["reason"] for r in seen["flood"]]
    assert all(not r[0]["ok"] for r in seen["flood"])
    assert sum(r.startswith("too many spawn requests") for r in reasons) > 250  # unread
    assert code == 0, out  # j5 never announced itself: parked apart, no failure
    result = load_result(run_dir)
    assert result["completed"] and result["parked_joiners"] == ["j5"]
    refused = [e for e in result["events"] if e["kind"] == "refused"]
    assert 1 < len(refused) <= 80, len(refused)
    assert sum(e.get("repeated", 1) for e in refused) == 301  # every refusal counted
    assert len(json.dumps(result)) < 100_000
    assert_poses_equal_in_process(run_dir / "run.mcap", EXP7, info["run_id"], besides=("j5",))


def test_a_run_folder_is_the_users_alone_whatever_the_umask(plain_attack):
    """Run folders had been 0755 and their files 0644 under umask 022."""
    run_dir, _info, _seen, _code, _out = plain_attack
    assert stat.S_IMODE(run_dir.stat().st_mode) == 0o700
    assert stat.S_IMODE(run_dir.parent.stat().st_mode) == 0o700  # made by the run too
    found = list(run_dir.rglob("*"))
    assert {p.name for p in found} >= {"run.json", "result.json", "run.mcap", "config.toml",
                                       "logs", "world.log", "world.rejected.json"}
    for path in found:
        want = 0o700 if path.is_dir() else 0o600
        assert stat.S_IMODE(path.stat().st_mode) == want, path


# -- a joiner that stalls and comes back, again and again ---------------------------
#: Far from every robot's way in exp7 with NEAR_GOAL (its map -6.5..8.5 x -0.5..10.5,
#: the formation ending near (2..4.5, 4..7)).
NEAR_GOAL_CORNER = [8.0, 10.0, 0.0]


def test_a_joiner_that_stalls_again_and_again_is_given_up_and_fails_no_run(tmp_path):
    """A joiner that stalled (no command within sim.tick_deadline_s), sent one command to
    be driven again and stalled again held every tick for the whole deadline: one spare
    identity set the run's pace (a review's finding). At its JOINER_STALLS-th stall its
    robot is parked for good, apart; its commands, its token and its spawn bring it back
    no more, and the configured swarm's run ends as its own."""
    from swarm.bus.codec import cmd_msg
    from swarm.model.joiners import JOINER_STALLS
    from tests.integration.test_watchdog import OPEN_UNTIL_S, exp7_with
    run_dir = tmp_path / "run"
    proc = start_swarm("up", exp7_with(tmp_path, {}), "--rate", "4", "--wait-for-joins",
                       OPEN_UNTIL_S, "--out", str(run_dir))
    try:
        wait_for_ticks(run_dir)
        info = json.loads((run_dir / "run.json").read_text())
        run, events, clock = info["run_id"], [], {}
        session = open_session("client", connect=[info["endpoint"]])
        try:
            session.declare_subscriber(f"swarm/{run}/event/*", lambda s: events.append(
                (str(s.key_expr).rsplit("/", 1)[-1], msgpack.unpackb(s.payload.to_bytes()))))
            session.declare_subscriber(f"swarm/{run}/clock", lambda s: clock.update(
                msgpack.unpackb(s.payload.to_bytes())))
            first = spawn(session, run, "j1", NEAR_GOAL_CORNER)[0]
            assert first["ok"] is True, first
            token = session.liveliness().declare_token(f"swarm/{run}/alive/follower/j1")

            def seen(kind: str, n: int, what: str) -> list[dict]:
                deadline = time.monotonic() + liveness_s(30.0)
                while time.monotonic() < deadline:
                    found = [b for k, b in list(events) if k == kind and b.get("robot") == "j1"]
                    if len(found) >= n:
                        return found
                    time.sleep(0.02)
                raise AssertionError(f"no {what}: {events[-8:]}")

            for n in range(1, JOINER_STALLS):
                seen("stalled", n, f"stall {n}")
                session.put(f"swarm/{run}/cmd/j1", cmd_msg(clock["tick"], clock["t"], 0.0, 0.0))
                seen("rejoin", n, f"rejoin {n}")
            leave = seen("leave", 1, "giving up")[0]
            assert leave["reason"] == f"stalled {JOINER_STALLS} times: not driven again"
            session.put(f"swarm/{run}/cmd/j1", cmd_msg(clock["tick"], clock["t"], 0.0, 0.0))
            token.undeclare()  # and back again: a token's return had unparked it
            token = session.liveliness().declare_token(f"swarm/{run}/alive/follower/j1")
            again = spawn(session, run, "j1", NEAR_GOAL_CORNER, sid="cc")[0]
            assert again["ok"] is False and "not driven again" in again["reason"], again
            time.sleep(liveness_s(1.0))
            kinds = [k for k, b in events if b.get("robot") == "j1"]
            assert kinds.count("rejoin") == JOINER_STALLS - 1, kinds
            assert kinds.count("stalled") == JOINER_STALLS - 1, kinds
            token.undeclare()
        finally:
            session.close()
    finally:
        code, out = finish(proc)
    assert code == 0, out
    result = load_result(run_dir)
    assert result["completed"] and result["parked_joiners"] == ["j1"], result["parked"]
    assert result["parked"] == []
    assert_a_fork_keeps_j1_given_up(run_dir, exp7_with(tmp_path, {}), result["sim_time_s"],
                                    leave["reason"])


def assert_a_fork_keeps_j1_given_up(run_dir: Path, config: str, at_s: float, reason: str
                                    ) -> None:
    """World's snapshot holds its rules for j1, and a fork's world takes them up again: j1
    stays given up on there, not a joiner with a new budget of stalls."""
    from swarm.config import load_config, to_scenario
    from swarm.logs.snapshots import read_snapshot
    from swarm.model.joiners import JOINER_STALLS
    from swarm.model.lockstep import Lockstep
    snap = read_snapshot(run_dir / "run.mcap", at_s)
    assert snap.world["joiners"] == {"added": ("j1",), "stalls": (("j1", JOINER_STALLS),),
                                     "given_up": ("j1",)}, snap.world["joiners"]
    cfg = load_config(config)
    fork = Lockstep.restored(to_scenario(cfg), cfg.sim.seed, snap.world).joiners
    assert fork.given_up == {"j1"} and fork.given_up_reason("j1") == reason
