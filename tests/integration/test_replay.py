"""``swarm replay`` and ``swarm log diff`` on real distributed runs: under latency, jitter,
dropout and pose noise every robot's controller (the leader, the followers, a scheduled
joiner, one that joined by hand with ``swarm join``) replays its logged commands to the
bit, from either log layout; the distributed and the in-process run do not part."""

from __future__ import annotations

import subprocess
import tomllib

import pytest
import tomli_w

from swarm.logs.replay import replay_log
from tests.conftest import CONFIGS
from tests.integration.helpers import JOINER_WALL_S, run_swarm, start_swarm, swarm_cmd, swarm_env
from tests.integration.test_resilience import TWO_FOLLOWERS, finish, wait_for_ticks
from tests.tiers import liveness_s

ROBOTS = ("leader", "f1", "f2", "f3", "f4", "late")
JOIN = {"at": 1.0, "join": {"id": "late", "start": [-2.5, 3.5, 0.0], "d": 2.5,
                             "phi": -0.5236}}


def faulty_config(per_tick: bool) -> dict:
    doc = tomllib.loads((CONFIGS / "exp7.toml").read_text())
    doc.setdefault("sim", {}).update(max_time_s=8.0, seed=5)
    doc["events"] = [JOIN]
    doc["faults"] = {"latency_s": 0.1, "jitter_s": 0.03, "dropout": 0.2}
    doc["noise"] = {"pose_sigma_m": 0.02, "heading_sigma_rad": 0.01}
    if per_tick:
        doc["log"] = {"per_robot_max": 0}
    return doc


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("replay")
    out = {}
    for name, per_tick, mode in (("distributed", False, ()), ("per_tick", True, ()),
                                 ("in_process", False, ("--in-process",))):
        cfg = base / f"{name}.toml"
        cfg.write_text(tomli_w.dumps(faulty_config(per_tick)))
        r = run_swarm("up", str(cfg), *mode, "--out", str(base / name))
        assert r.returncode in (0, 1), r.stdout + r.stderr  # 8 s: it need not converge
        out[name] = base / name / "run.mcap"
    return out


@pytest.mark.parametrize("log", ["distributed", "per_tick", "in_process"])
def test_every_robot_replays_identical(runs, log):
    for robot in ROBOTS:
        c = replay_log(runs[log], robot).comparison
        assert c.identical, (robot, c.first)
        assert c.compared == (161 if robot != "late" else 141), robot
        dropped = [s for s, _ in c.pairs if s.rx is not None and s.rx[0]]
        assert dropped, robot  # the fault layer acted, and its replay did the same


def test_the_command_line_says_identical_or_where_it_differs(runs):
    same = run_swarm("replay", str(runs["distributed"]), "--robot", "f2")
    assert same.returncode == 0, same.stdout + same.stderr
    assert "identical" in same.stdout
    other = run_swarm("replay", str(runs["per_tick"]), "--robot", "f2", "--law", "lphi")
    assert other.returncode == 1, other.stdout + other.stderr
    assert "differs from tick" in other.stdout


def test_the_distributed_and_the_in_process_run_do_not_part(runs):
    for other in ("in_process", "per_tick"):  # the same run, logged either way
        r = run_swarm("log", "diff", str(runs["distributed"]), str(runs[other]))
        assert r.returncode == 0, r.stdout + r.stderr
        assert "identical" in r.stdout


def test_a_follower_that_joined_by_hand_replays_identical(tmp_path):
    doc = tomllib.loads(TWO_FOLLOWERS)
    doc["sim"] = {"max_time_s": 20.0, "seed": 9}
    doc["faults"] = {"latency_s": 0.05, "dropout": 0.1}
    cfg = tmp_path / "two.toml"
    cfg.write_text(tomli_w.dumps(doc))
    run_dir = tmp_path / "run"
    # the 20 s simulated over JOINER_WALL_S of wall time (it was --rate 4, 5 s: a joiner
    # took more than 6 s to be admitted once on a loaded machine, test_resilience)
    rate = 20.0 / liveness_s(JOINER_WALL_S)
    proc = start_swarm("up", str(cfg), "--rate", f"{rate:g}", "--out", str(run_dir))
    wait_for_ticks(run_dir)
    joiner = subprocess.Popen(swarm_cmd("join", str(run_dir), "--start", "0.5,2.5,0",
                                        "--d", "2.0", "--phi", "0.0", "--id", "f3"),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=swarm_env())
    code, out = finish(proc)
    joined = joiner.communicate(timeout=liveness_s(30))
    assert code in (0, 1) and joiner.returncode == 0, (out, joined)
    r = replay_log(run_dir / "run.mcap", "f3")
    assert r.joined == "join by hand" and r.first_tick > 0
    assert r.comparison.identical and r.comparison.compared > 20, r.comparison.first
