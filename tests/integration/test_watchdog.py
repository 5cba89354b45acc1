"""The lockstep watchdog: a controller that is alive but silent does not hang the run."""

from __future__ import annotations

import os
import signal
import time

from swarm.bus.session import LEASE_MS
from swarm.logs.verify import verify
from tests.integration.helpers import NEAR_GOAL, config_variant, load_result, start_swarm
from tests.integration.test_resilience import assert_in_bar, finish, wait_for_ticks

#: exp7 with a short deadline, so the test is quick; the default is 5 s.
DEADLINE_S = 1.5
#: exp7 with NEAR_GOAL converges near t = 19 s; kept open to 36 s (9 s of wall time at
#: --rate 4), the run gives a robot held up for 4.5 s of wall time early on 3 s of wall
#: time or more to answer again before it could end without it.
OPEN_UNTIL_S = "36"


def exp7_with(tmp_path, changes: dict) -> str:
    return str(config_variant(tmp_path, "exp7", {
        **NEAR_GOAL, "sim.tick_deadline_s": DEADLINE_S, **changes}, name="exp7-dog"))


def test_a_hung_follower_is_stalled_within_the_deadline_and_rejoins(tmp_path):
    """f2's loop blocks for 4 s at t = 8 s (its session stays up): world parks it after
    the deadline, the others go on, and it drives again once it answers."""
    cfg = exp7_with(tmp_path, {"faults.hangs": [{"robot": "f2", "at_s": 8.0, "wall_s": 4.0}]})
    run_dir = tmp_path / "run"
    code, out = finish(start_swarm("up", cfg, "--rate", "4", "--wait-for-joins", OPEN_UNTIL_S,
                                   "--out", str(run_dir)))
    assert code == 0, out
    result = load_result(run_dir)
    kinds = [(e["kind"], e.get("robot")) for e in result["events"]]
    assert ("stalled", "f2") in kinds and ("rejoin", "f2") in kinds, kinds
    assert kinds.index(("stalled", "f2")) < kinds.index(("rejoin", "f2"))
    stalled = next(e for e in result["events"] if e["kind"] == "stalled")
    assert DEADLINE_S <= stalled["waited_s"] < DEADLINE_S + 1.0  # the watchdog's 1/4 steps
    assert stalled["t"] >= 8.0
    assert result["completed"] and result["parked"] == [] and not result["collisions"]
    for robot in result["robots"]:
        assert_in_bar(robot)


def test_a_follower_frozen_by_sigstop_is_detected_and_recovers_on_sigcont(tmp_path):
    run_dir = tmp_path / "run"
    proc = start_swarm("up", exp7_with(tmp_path, {}), "--rate", "4", "--wait-for-joins",
                       OPEN_UNTIL_S, "--out", str(run_dir))
    pids = wait_for_ticks(run_dir)
    os.kill(pids["f3"], signal.SIGSTOP)
    time.sleep(DEADLINE_S + 3.0)  # longer than the 3 s lease: world sees it gone, too
    os.kill(pids["f3"], signal.SIGCONT)
    code, out = finish(proc)
    result = load_result(run_dir)
    assert code == (1 if result["collisions"] else 0), out  # a collision fails a run
    kinds = [(e["kind"], e.get("robot")) for e in result["events"]]
    lost = [k for k in kinds if k in (("stalled", "f3"), ("leave", "f3"))]
    assert lost, kinds  # the watchdog (or the lease, if it runs out first) noticed
    assert ("rejoin", "f3") in kinds, kinds
    assert result["completed"] and result["parked"] == []
    # f3 is held still wherever SIGSTOP caught it, which depends on the machine's load:
    # a neighbour may run into it there (Algorithm 1's repulsion is no guarantee), but
    # no one else collides
    assert all("f3" in (c["a"], c["b"]) for c in result["collisions"]), result["collisions"]
    for robot in result["robots"]:
        assert_in_bar(robot)


def test_a_recorder_that_lost_its_session_is_no_whole_log(tmp_path):
    """The recorder frozen (SIGSTOP) well past the lease: the router drops its session,
    and what world put meanwhile is not in the log, though the recorder's session comes
    back and it may log the run's end. result.json had called such a log whole
    (``mcap_complete`` true over 800 missing ticks of exp7 at --rate 10)."""
    run_dir = tmp_path / "run"
    proc = start_swarm("up", exp7_with(tmp_path, {}), "--rate", "4", "--wait-for-joins",
                       OPEN_UNTIL_S, "--out", str(run_dir))
    pids = wait_for_ticks(run_dir)
    os.kill(pids["recorder"], signal.SIGSTOP)
    time.sleep(LEASE_MS / 1000 + 3.0)  # past the lease however late the router looks
    os.kill(pids["recorder"], signal.SIGCONT)
    _code, out = finish(proc)
    result = load_result(run_dir)
    lost = [e for e in result["events"]
            if e["kind"] == "leave" and e.get("token") == "recorder/recorder"]
    assert lost, result["events"]
    assert result["mcap_complete"] is False and result["completed"], out
    assert f"the recorder lost its session at t = {lost[0]['t']:.2f} s" in out, out
    assert verify(run_dir / "run.mcap").missing is not None  # the gap, named
