"""A living swarm: joins at runtime, killed processes, nothing hangs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from swarm.logs.compare import first_difference
from swarm.logs.verify import verify
from swarm.runner.outputs import ACCURACY_M, ACCURACY_RAD
from tests.conftest import CONFIGS
from tests.integration.helpers import (
    JOINER_WALL_S,
    NEAR_GOAL,
    at_once,
    config_variant,
    foxglove_view,
    kill_if_running,
    load_result,
    run_swarm,
    start_swarm,
    still_alive_after,
    swarm_cmd,
    swarm_env,
    zenoh_runtimes_once_sending,
)
from tests.tiers import liveness_s
from tests.unit.test_fork import bus_from

#: The documented bound on noticing a killed controller (docs/resilience.md), on an
#: idle machine: scaled by SWARM_TEST_SLOWDOWN (liveness_s) like every wall-time budget.
DETECTION_BOUND_S = 1.0

TWO_FOLLOWERS = """
name = "exp7-two"
[world]
obstacles = [[5.5, 5.5], [5.5, 6.5]]
[leader]
start = [1.5, 5.5, 0.0]
goal  = [10.5, 6.5, 0.767]
[[followers]]
start = [-3.5, 7.5, 0.0]
d = 2.5
phi = 0.5236
[[followers]]
start = [-1.5, 5.0, 0.0]
d = 1.0
phi = 0.0
"""
#: TWO_FOLLOWERS with exp7's NEAR_GOAL: converged at t = 19.45 s instead of 52.55 s.
TWO_FOLLOWERS_NEAR = TWO_FOLLOWERS.replace("goal  = [10.5, 6.5, 0.767]",
                                           f"goal  = {NEAR_GOAL['leader.goal']}")
assert TWO_FOLLOWERS_NEAR != TWO_FOLLOWERS


def wait_for_ticks(run_dir: Path, timeout: float = 30.0) -> dict:
    """pids.json, once the run is ticking: its log holds the first second of simulated
    time (the recorder's file stays empty until its first chunk, FLUSH_EVERY_S)."""
    deadline = time.monotonic() + liveness_s(timeout)
    while time.monotonic() < deadline:
        if (run_dir / "pids.json").exists() and (run_dir / "run.json").exists():
            mcap = run_dir / "run.mcap"
            if mcap.exists() and mcap.stat().st_size > 0:
                return json.loads((run_dir / "pids.json").read_text())
        time.sleep(0.05)
    raise AssertionError("the run never got going")


def world_snapshot(run_dir: Path) -> dict:
    """World's snapshot of the run now (its tick, poses, parked robots, live tokens)."""
    from swarm.bus.codec import decode
    from swarm.bus.session import open_session

    info = json.loads((run_dir / "run.json").read_text())
    session = open_session("client", connect=[info["endpoint"]])
    try:
        replies = list(session.get(f"swarm/{info['run_id']}/snapshot", timeout=liveness_s(5.0)))
        return decode(replies[0].ok.payload.to_bytes())
    finally:
        session.close()


def parked_position(run_dir: Path, robot: str) -> tuple[float, float]:
    """Where world holds a parked robot, from world's snapshot."""
    snap = world_snapshot(run_dir)
    assert robot in snap["parked"], snap["parked"]
    return snap["poses"][robot][0], snap["poses"][robot][1]


def finish(proc: subprocess.Popen, timeout: float = 120.0) -> tuple[int, str]:
    try:
        out, err = proc.communicate(timeout=liveness_s(timeout))
    finally:
        kill_if_running(proc)
    return proc.returncode, out + err


def assert_in_bar(robot: dict) -> None:
    assert robot["distance_error_m"] <= ACCURACY_M, robot
    assert robot["angle_error_rad"] <= ACCURACY_RAD, robot


@pytest.fixture(scope="module")
def living(tmp_path_factory):
    """Three paced runs of the tests below, side by side (``at_once``): they mostly
    wait on the wall clock, for joiners and restarts."""
    return at_once(
        two_joins=lambda: two_followers_join_mid_run(tmp_path_factory.mktemp("two")),
        gone=lambda: a_scheduled_joiner_gone_before_its_tick(tmp_path_factory.mktemp("gone")),
        restarted=lambda: a_killed_follower_restarted(tmp_path_factory.mktemp("restart")))


def test_two_followers_join_mid_run_and_all_four_end_in_formation(living):
    living["two_joins"].result()


def test_a_scheduled_joiner_gone_before_its_tick_is_parked_and_a_join_drives_it(living):
    living["gone"].result()


def test_killed_follower_restarted_on_failure_rejoins_and_reaches_its_slot(living):
    living["restarted"].result()


def two_followers_join_mid_run(tmp_path: Path) -> None:
    cfg = tmp_path / "two.toml"
    cfg.write_text(TWO_FOLLOWERS_NEAR)
    run_dir = tmp_path / "run"
    # the two converge near t = 19 s: the run is kept open JOINER_WALL_S of wall time
    # (at --rate 4) for the joiners to start and connect (it was 10 s: see
    # a_scheduled_joiner_gone_before_its_tick, whose 6 s were too little once)
    proc = start_swarm("up", str(cfg), "--rate", "4", "--wait-for-joins",
                       f"{4 * liveness_s(JOINER_WALL_S):g}", "--out", str(run_dir))
    wait_for_ticks(run_dir)
    joins = [subprocess.Popen(swarm_cmd("join", str(run_dir), "--start", start, "--d", d,
                                        "--phi", phi, "--id", rid),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=swarm_env())
             for rid, start, d, phi in (("f3", "0.5,2.5,0", "2.0", "0.0"),
                                        ("f4", "-2.5,3.5,0", "2.5", "-0.5236"))]
    # a joiner is a node: zenoh on two workers (NODE_RUNTIME)
    assert zenoh_runtimes_once_sending(joins[0]) == {"app", "tx"}
    code, out = finish(proc)
    join_out = [j.communicate(timeout=liveness_s(30)) for j in joins]
    assert code == 0, out
    assert all(j.returncode == 0 for j in joins), join_out
    assert "joined as f3" in join_out[0][0] and "joined as f4" in join_out[1][0]
    result = load_result(run_dir)
    assert sorted(r["id"] for r in result["robots"]) == ["f1", "f2", "f3", "f4", "leader"]
    for robot in result["robots"]:
        assert_in_bar(robot)
    assert sorted(e["robot"] for e in result["events"] if e["kind"] == "join") == ["f3", "f4"]
    assert verify(run_dir / "run.mcap").missing is None  # the joiners' commands, snapshots


def test_a_join_onto_another_robot_is_refused_with_the_reason(tmp_path):
    run_dir = tmp_path / "run"
    proc = start_swarm("up", str(CONFIGS / "exp7.toml"), "--rate", "2", "--out", str(run_dir))
    try:
        pids = wait_for_ticks(run_dir)
        os.kill(pids["f2"], signal.SIGKILL)  # f2's robot is parked where it is now
        time.sleep(1.0)
        x, y = parked_position(run_dir, "f2")
        onto = run_swarm("join", str(run_dir), "--start", f"{x + 0.1},{y},0", "--slot", "auto")
        in_wall = run_swarm("join", str(run_dir), "--start", "5.5,6.0,0", "--slot", "auto")
    finally:
        proc.send_signal(signal.SIGINT)
        finish(proc)
    assert onto.returncode == 2
    assert onto.stderr.strip().startswith("swarm join: error: world refused j1: start "), \
        onto.stderr
    assert onto.stderr.strip().endswith("collides with f2")
    assert in_wall.returncode == 2
    assert "is inside an obstacle" in in_wall.stderr


def test_a_join_or_token_under_a_driven_robots_name_parks_nothing(tmp_path):
    """A joiner world refuses because its id is taken never showed that robot's token,
    so its leaving parks nobody; a token of the wrong role (``follower/leader``) is
    refused by world, and its leaving does not lose the leader; a reserved id is
    refused before the joiner connects."""
    from swarm.bus.session import open_session
    run_dir = tmp_path / "run"
    proc = start_swarm("up", str(CONFIGS / "exp7.toml"), "--rate", "2", "--out", str(run_dir))
    try:
        wait_for_ticks(run_dir)
        taken = run_swarm("join", str(run_dir), "--start", "0.5,9.5,0", "--d", "1",
                          "--phi", "0", "--id", "f1")
        reserved = run_swarm("join", str(run_dir), "--start", "0.5,9.5,0", "--d", "1",
                             "--phi", "0", "--id", "world")
        info = json.loads((run_dir / "run.json").read_text())
        with open_session("client", connect=[info["endpoint"]]) as forger:
            token = forger.liveliness().declare_token(
                f"swarm/{info['run_id']}/alive/follower/leader")
            first = world_snapshot(run_dir)["tick"]
            while world_snapshot(run_dir)["tick"] < first + 5:
                time.sleep(0.05)  # world has taken the token in by now, ticks later
            token.undeclare()
            # 40 ticks on, world has long had the token's end (and the joiners'): by
            # ticks, not by wall time, so a slow machine only makes the wait longer
            gone = world_snapshot(run_dir)["tick"]
            while (snap := world_snapshot(run_dir))["tick"] < gone + 40:
                assert snap["parked"] == [], snap["parked"]
                time.sleep(0.05)
            stopped_at = snap["tick"]
    finally:
        proc.send_signal(signal.SIGINT)
        finish(proc)
    assert taken.returncode == 2, taken.stderr
    assert "a robot named 'f1' is already in the run" in taken.stderr
    assert reserved.returncode == 2 and "--id: 'world' is no follower id" in reserved.stderr
    from swarm.logs.reader import iter_messages
    # what came before the Ctrl-C: the launcher then stops every process at once, and
    # world, still up, may log a token's end (seen: the planner's leave, ticks later)
    kinds = [m.topic.rsplit("/", 1)[1] for m in iter_messages(run_dir / "run.mcap")
             if "/event/" in m.topic and m.msg["tick"] <= stopped_at]
    assert "refused" in kinds  # world did refuse the join of f1
    assert not {"leave", "leader_lost", "stalled"} & set(kinds), kinds
    rejected = json.loads((run_dir / "logs" / "world.rejected.json").read_text())
    assert rejected.get("alive", 0) >= 1, rejected


def test_a_joiner_that_never_announces_itself_has_its_robot_parked(tmp_path):
    """World said yes to a spawn, and no token came (the joiner died, or its reply was
    lost): within tick_deadline_s the robot is parked (a leave event), so the run is
    not left with a robot nobody drives, and a join under its id could drive it."""
    from swarm.bus.codec import encode
    from swarm.bus.session import open_session
    cfg = tmp_path / "exp7-deadline.toml"
    cfg.write_text((CONFIGS / "exp7.toml").read_text().replace(
        'name = "exp7"', 'name = "exp7d"', 1) + "\n[sim]\ntick_deadline_s = 2.0\n")
    run_dir = tmp_path / "run"
    proc = start_swarm("up", str(cfg), "--rate", "2", "--out", str(run_dir))
    try:
        wait_for_ticks(run_dir)
        info = json.loads((run_dir / "run.json").read_text())
        with open_session("client", connect=[info["endpoint"]]) as silent:
            request = encode({"id": "j9", "start": [0.5, 9.5, 0.0], "d": 3.5, "phi": 0.0})
            replies = list(silent.get(f"swarm/{info['run_id']}/spawn/j9", payload=request,
                                      timeout=liveness_s(5.0)))
            assert replies and replies[0].ok is not None
            deadline = time.monotonic() + liveness_s(60)
            while "j9" not in world_snapshot(run_dir)["parked"]:
                assert time.monotonic() < deadline, "j9 never parked"
                time.sleep(0.1)
    finally:
        proc.send_signal(signal.SIGINT)
        finish(proc)
    from swarm.logs.reader import iter_messages
    leaves = [(m.msg.get("robot"), m.msg.get("reason"))
              for m in iter_messages(run_dir / "run.mcap") if m.topic.endswith("/leave")]
    # j9's leave is the first; what follows it may be the stop's (the Ctrl-C above
    # stops every process at once, and world, still up, can log the planner's token or
    # a follower leaving: seen under load, the planner's token at the next tick)
    assert leaves[:1] == [("j9", "never announced itself")], leaves


def a_scheduled_joiner_gone_before_its_tick(tmp_path: Path) -> None:
    """The process of a join of the config dies before its tick: at the tick world
    adds the robot, and since no token is there it parks it within tick_deadline_s
    (a leave event), instead of leaving a robot nobody drives, so that the run could
    never converge; ``swarm join --id`` then drives it, and the run completes."""
    cfg = tmp_path / "late.toml"
    cfg.write_text(TWO_FOLLOWERS_NEAR.replace('"exp7-two"', '"exp7-gone"') + SCHEDULED.replace(
        "[sim]", "[sim]\ntick_deadline_s = 2.0").replace("at = 12.0", "at = 24.0"))
    run_dir = tmp_path / "run"
    # the others converge near t = 19 s, "late" is parked near t = 32 s (2 s of wall
    # time after its tick): the run is kept open JOINER_WALL_S of wall time more (at
    # --rate 4) for the joiner to start, connect and be admitted. 6 s had been too
    # little once on a loaded machine (the integration tier and two busy loops on 2
    # cores): the run ended "converged, but parked: late" with no request from the
    # joiner yet.
    hold_s = 32.0 + 4 * liveness_s(JOINER_WALL_S)
    proc = start_swarm("up", str(cfg), "--rate", "4", "--wait-for-joins", f"{hold_s:g}",
                       "--out", str(run_dir))
    joiner, joined = None, (None, "")
    try:
        pids = wait_for_ticks(run_dir)
        assert world_snapshot(run_dir)["tick"] < 280  # the join is at tick 480
        os.kill(pids["late"], signal.SIGKILL)
        deadline = time.monotonic() + liveness_s(60)
        while "late" not in world_snapshot(run_dir)["parked"]:
            assert time.monotonic() < deadline, "late never parked"
            time.sleep(0.1)
        joiner = start_swarm("join", str(run_dir), "--id", "late", "--start", "-2.5,3.5,0",
                             "--d", "2.5", "--phi", "-0.5236")
        code, out = finish(proc)
    finally:
        kill_if_running(proc)
        if joiner is not None:
            joined = finish(joiner)
    assert code == 0, (out, joined)
    result = load_result(run_dir)
    assert result["completed"] and result["parked"] == [] and result["collisions"] == []
    kinds = [(e["kind"], e.get("robot"), e.get("reason")) for e in result["events"]
             if e.get("robot") == "late"]
    assert kinds[:3] == [("join", "late", None), ("leave", "late", "never announced itself"),
                         ("rejoin", "late", None)], kinds


def test_killed_follower_is_detected_parked_and_the_others_complete(tmp_path):
    """exp7 with NEAR_GOAL: f4 is killed (a parked f2 could hold f3 off its slot there,
    which is no robot's fault)."""
    run_dir = tmp_path / "run"
    proc = start_swarm("up", str(config_variant(tmp_path, "exp7", NEAR_GOAL)), "--rate", "4",
                       "--out", str(run_dir))
    pids = wait_for_ticks(run_dir)
    killed_at = time.time()
    os.kill(pids["f4"], signal.SIGKILL)
    code, out = finish(proc)
    assert code == 1, out  # a robot was lost: not a clean run
    result = load_result(run_dir)
    assert result["parked"] == ["f4"] and result["collisions"] == []
    assert result["reason"] == "converged, but parked: f4"
    leave = [e for e in result["events"] if e["kind"] == "leave" and e.get("robot") == "f4"]
    assert len(leave) == 1
    delay = leave[0]["wall"] - killed_at
    assert 0 <= delay < liveness_s(DETECTION_BOUND_S), f"detected after {delay:.3f} s"
    for robot in result["robots"]:
        if robot["id"] != "f4":
            assert_in_bar(robot)
    exits = [e for e in result["events"] if e["kind"] == "process_exit"]
    assert [(e["process"], e["exit_code"]) for e in exits] == [("f4", -9)]
    assert verify(run_dir / "run.mcap").missing is None  # the leave is in the log
    # a fork after the loss: f4 stays parked (no controller put its state), the rest is
    # the run from the fork's tick on, byte for byte
    fork = tmp_path / "fork"
    r = run_swarm("up", "--from", str(run_dir / "run.mcap"), "--at", str(leave[0]["t"] + 5),
                  "--in-process", "--out", str(fork))
    assert r.returncode == 1, r.stdout + r.stderr
    forked = load_result(fork)
    assert forked["parked"] == ["f4"] and forked["counts"] == result["counts"]
    tick = forked["parent"]["tick"]
    assert bus_from(fork / "run.mcap", tick) == \
        [m for m in bus_from(run_dir / "run.mcap", tick) if m[0] != "event/start"]


def a_killed_follower_restarted(tmp_path: Path) -> None:
    # the others converge near t = 19 s: 10 s of wall time for f2's restart
    run_dir = tmp_path / "run"
    proc = start_swarm("up", str(config_variant(tmp_path, "exp7", NEAR_GOAL)), "--rate", "2",
                       "--restart", "on-failure", "--out", str(run_dir))
    pids = wait_for_ticks(run_dir)
    os.kill(pids["f2"], signal.SIGKILL)
    code, out = finish(proc)
    assert code == 0, out
    result = load_result(run_dir)
    kinds = [(e["kind"], e.get("robot") or e.get("process")) for e in result["events"]]
    assert ("leave", "f2") in kinds and ("restart", "f2") in kinds and ("rejoin", "f2") in kinds
    assert result["parked"] == [] and result["completed"]
    for robot in result["robots"]:
        assert_in_bar(robot)
    assert verify(run_dir / "run.mcap").missing is None  # leave, rejoin, the new f2's


def test_killed_world_leaves_no_process_after_5s(tmp_path):
    run_dir = tmp_path / "run"
    proc = start_swarm("up", str(CONFIGS / "exp7.toml"), "--rate", "2", "--out", str(run_dir))
    pids = wait_for_ticks(run_dir)
    os.kill(pids["world"], signal.SIGKILL)
    t0 = time.monotonic()
    code, out = finish(proc, timeout=10)
    assert still_alive_after(pids, 5.0 - (time.monotonic() - t0)) == []
    assert code == 1 and "world exited" in out


def test_killed_leader_followers_hold_no_collision_clear_reason(tmp_path):
    # world waits for a lost leader's command until it knows it lost, so the pace only
    # has to leave the kill early in the run
    run_dir = tmp_path / "run"
    proc = start_swarm("up", str(CONFIGS / "exp7.toml"), "--rate", "8", "--out", str(run_dir))
    pids = wait_for_ticks(run_dir)
    os.kill(pids["leader"], signal.SIGKILL)
    code, out = finish(proc)
    assert code == 1
    result = load_result(run_dir)
    assert result["collisions"] == [] and not result["completed"]
    assert result["reason"].startswith("leader lost at t = ")
    assert "leader lost at t = " in out
    assert [e["kind"] for e in result["events"]].count("leader_lost") == 1
    for robot in result["robots"]:
        if robot["role"] == "follower":  # in their slots around the parked leader
            assert_in_bar(robot)


SCHEDULED = """
[sim]
max_time_s = 120.0
[[events]]
at = 12.0
join = { id = "late", start = [-2.5, 3.5, 0.0], d = 2.5, phi = -0.5236 }
"""


@pytest.fixture(scope="module")
def scheduled(tmp_path_factory):
    base = tmp_path_factory.mktemp("scheduled")
    cfg = base / "scheduled.toml"
    cfg.write_text(TWO_FOLLOWERS_NEAR.replace('"exp7-two"', '"exp7-late"') + SCHEDULED)
    return cfg, {name: run_swarm("up", str(cfg), *extra, "--out", str(base / name))
                 for name, extra in (("a", ()), ("b", ()), ("inproc", ("--in-process",)))}, base


def test_a_join_scheduled_in_the_config_is_deterministic(scheduled):
    _cfg, runs, base = scheduled
    for name, r in runs.items():
        assert r.returncode == 0, (name, r.stdout + r.stderr)
    assert first_difference(base / "a" / "run.mcap", base / "b" / "run.mcap") is None
    assert first_difference(base / "a" / "run.mcap", base / "inproc" / "run.mcap") is None
    # the scene of the join's tick (240, a scene tick) shows the joiner's slot in both
    scenes = foxglove_view(base / "a" / "run.mcap")
    assert scenes == foxglove_view(base / "inproc" / "run.mcap")
    slots = [len(next(e for e in json.loads(scenes["/foxglove/scene"][k])["entities"]
                      if e["id"] == "slots")["spheres"]) for k in (23, 24)]
    assert slots == [2, 3]  # ticks 230 and 240
    result = load_result(base / "a")
    join = [e for e in result["events"] if e["kind"] == "join"]
    assert [(e["robot"], e["tick"]) for e in join] == [("late", 240)]
    for robot in result["robots"]:
        assert_in_bar(robot)
