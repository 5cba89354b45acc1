"""Robot pools (``swarm up --robots-per-process K``): several followers a process, one
session, each robot's own command key, token, link and noise. The run is the one of a
process per follower, so the in-process run's: its log's bus messages byte for byte.
A pool that dies takes its robots' tokens with it, and world parks them together."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import msgpack
import pytest
import tomli_w

from swarm.bus.messages import decode_cmds
from swarm.logs.reader import iter_messages
from swarm.logs.verify import verify
from swarm.runner.scenarios import grid_scenario
from tests.conftest import CONFIGS
from tests.integration.helpers import at_once, load_result, run_swarm, start_swarm
from tests.integration.test_resilience import assert_in_bar, finish, wait_for_ticks
from tests.tiers import liveness_s

#: The network and sensors of every robot faulty and noisy: each robot's draws are its
#: own link's and its own sensors', wherever they are computed.
FAULTS = {"latency_s": 0.1, "jitter_s": 0.04, "dropout": 0.15}
NOISE = {"pose_sigma_m": 0.02, "heading_sigma_rad": 0.01, "v_sigma_mps": 0.01,
         "omega_sigma_radps": 0.01}


def bus(mcap: Path) -> list[tuple[str, bytes]]:
    """Every bus message of a log, by key (the run id left out) and bytes, sorted."""
    return sorted((m.topic.split("/", 2)[2], m.data) for m in iter_messages(mcap)
                  if m.topic.startswith("swarm/"))


def processes(run_dir: Path) -> set[str]:
    return set(json.loads((run_dir / "pids.json").read_text())) - {"launcher"}


def in_process(config: Path, out: Path) -> list[tuple[str, bytes]]:
    r = run_swarm("up", str(config), "--in-process", "--out", str(out))
    assert r.returncode in (0, 1), r.stdout + r.stderr
    return bus(out / "run.mcap")


@pytest.mark.parametrize("extra", [(), ("--secure",)], ids=["plain", "secure"])
def test_pools_of_two_are_the_in_process_run_byte_for_byte(tmp_path, extra):
    """exp7's four followers in two pools (robot by robot: below the batch size); under
    --secure each pool presents an identity of its own, which speaks for its robots."""
    run_dir = tmp_path / "pools"
    r = run_swarm("up", str(CONFIGS / "exp7.toml"), "--robots-per-process", "2", *extra,
                  "--out", str(run_dir))
    assert r.returncode == 0, r.stdout + r.stderr
    assert processes(run_dir) == {"world", "planner", "recorder", "leader", "pool1", "pool2"}
    result = load_result(run_dir)
    assert result["completed"] and result["rejected_total"] == 0
    logged = bus(run_dir / "run.mcap")
    assert logged == in_process(CONFIGS / "exp7.toml", tmp_path / "inproc")
    assert {k for k, _ in logged if k.startswith("state/")} == \
        {"state/world", "state/leader", "state/f1", "state/f2", "state/f3", "state/f4"}
    assert verify(run_dir / "run.mcap").missing is None  # the pools' snapshots too
    if extra:
        assert (run_dir / "secrets" / "pool1.json5").exists()


def grid_config(tmp_path: Path, n: int, sim_s: float) -> Path:
    """A grid of ``n`` followers for ``sim_s`` simulated seconds, every link faulty and
    every sensor noisy."""
    doc = grid_scenario(n, seed=n)
    doc["sim"] = {**doc.get("sim", {}), "max_time_s": sim_s, "seed": 7}
    doc.update(faults=FAULTS, noise=NOISE)
    config = tmp_path / f"grid{n}.toml"
    config.write_text(tomli_w.dumps(doc))
    return config


def assert_own_network_records(logged: list[tuple[str, bytes]], tick: int, n: int) -> None:
    """At ``tick`` every follower's command carries its own robot's network record: the
    robots of one pool drew their own delays and losses."""
    payloads = [data for key, data in logged if key.startswith("cmd/f")]
    for key, data in logged:  # a large run logs world's cmds as they are
        if key == "cmds":
            payloads += [cmd for robot, cmd in decode_cmds(data).cmds if robot != "leader"]
    cmds = [c for c in map(msgpack.unpackb, payloads) if c["tick"] == tick]
    assert len(cmds) == n
    assert len({c["rx"]["delay"] for c in cmds if "rx" in c}) > n // 3
    assert {c["obs_tick"] for c in cmds} != {tick}


@pytest.mark.parametrize(("n", "per_process", "sim_s", "pools"), [
    (33, 8, 5.0, 5),  # 8, 8, 8, 8 and 1 robots, each stepped alone (batch_pays: no)
    (128, 64, 2.0, 2),  # two of 64, a batch law's robots at once (batch_pays: yes)
], ids=["33-in-8s", "128-in-64s"])
def test_pools_with_faults_and_noise_are_the_in_process_run_byte_for_byte(
        tmp_path, n, per_process, sim_s, pools):
    """Every link faulty and every sensor noisy: each command carries its own robot's
    network record, and the log is the in-process run's, byte for byte."""
    from swarm.nodes.pool import batch_pays
    assert batch_pays(per_process, n + 1) == (per_process == 64)
    config = grid_config(tmp_path, n, sim_s)
    run_dir = tmp_path / "pools"
    r = run_swarm("up", str(config), "--robots-per-process", str(per_process), "--out",
                  str(run_dir), timeout=liveness_s(240))
    assert r.returncode in (0, 1), r.stdout + r.stderr  # short: not converged, no matter
    assert {p for p in processes(run_dir) if p.startswith("pool")} == \
        {f"pool{k}" for k in range(1, pools + 1)}
    logged = bus(run_dir / "run.mcap")
    assert logged == in_process(config, tmp_path / "inproc")
    assert_own_network_records(logged, 20, n)


def kill_a_pool(folder: Path, pool: str, *restart: str) -> tuple[Path, int, str]:
    """exp7 in pools of two at --rate 4, ``pool`` killed once it ticks: the run folder,
    the launcher's exit code and output."""
    run_dir = folder / "run"
    proc = start_swarm("up", str(CONFIGS / "exp7.toml"), "--rate", "4", *restart,
                       "--robots-per-process", "2", "--out", str(run_dir))
    pids = wait_for_ticks(run_dir)
    os.kill(pids[pool], signal.SIGKILL)
    code, out = finish(proc)
    return run_dir, code, out


@pytest.fixture(scope="module")
def killed_pools(tmp_path_factory):
    """The two runs below, side by side (``at_once``): paced, they mostly wait."""
    return at_once(
        parked=lambda: kill_a_pool(tmp_path_factory.mktemp("parked"), "pool2"),
        restarted=lambda: kill_a_pool(tmp_path_factory.mktemp("restarted"), "pool1",
                                      "--restart", "on-failure"))


def test_a_killed_pool_parks_its_robots_together(killed_pools):
    """SIGKILL to the pool of f3 and f4: both tokens go with its session, world parks
    both (a leave event each, at the same tick) and the others complete."""
    run_dir, code, out = killed_pools["parked"].result()
    assert code == 1, out  # robots were lost: not a clean run
    result = load_result(run_dir)
    assert result["parked"] == ["f3", "f4"] and result["collisions"] == []
    leaves = {e["robot"]: e["tick"] for e in result["events"] if e["kind"] == "leave"}
    assert set(leaves) == {"f3", "f4"}
    assert leaves["f3"] == leaves["f4"]
    exits = [(e["process"], e["exit_code"]) for e in result["events"]
             if e["kind"] == "process_exit"]
    assert exits == [("pool2", -9)]
    for robot in result["robots"]:
        if robot["id"] in ("leader", "f1", "f2"):
            assert_in_bar(robot)


def test_a_pool_restarted_on_failure_drives_its_robots_again(killed_pools):
    run_dir, code, out = killed_pools["restarted"].result()
    assert code == 0, out
    result = load_result(run_dir)
    kinds = [(e["kind"], e.get("robot") or e.get("process")) for e in result["events"]]
    for robot in ("f1", "f2"):
        assert ("leave", robot) in kinds and ("rejoin", robot) in kinds
    assert ("restart", "pool1") in kinds
    assert result["parked"] == [] and result["completed"]
    for robot in result["robots"]:
        assert_in_bar(robot)


@pytest.mark.parametrize(("args", "line"), [
    (("--robots-per-process", "0"),
     "swarm: error: --robots-per-process: must be a whole number >= 1 (got '0')"),
    (("--robots-per-process", "-3"),
     "swarm: error: --robots-per-process: must be a whole number >= 1 (got '-3')"),
    (("--robots-per-process", "two"),
     "swarm: error: --robots-per-process: must be a whole number >= 1 (got 'two')"),
    (("--robots-per-process", "2", "--in-process"),
     "swarm: error: --robots-per-process: a distributed run's flag (it says how many "
     "followers share a process), not --in-process"),
], ids=["zero", "negative", "word", "in-process"])
def test_a_bad_pool_size_is_one_line(tmp_path, args, line):
    r = run_swarm("up", str(CONFIGS / "exp7.toml"), *args, "--out", str(tmp_path / "o"))
    assert r.returncode == 2
    assert r.stderr.strip() == line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(("args", "line"), [
    ((), "swarm node: error: --robots: a pool drives at least one follower "
         "(--robots f1,f2,...)"),
    (("--robots", "f1,f9"), "swarm node: error: --robots: 'f9' is not a follower of "),
    (("--robots", "f1,f1"), "swarm node: error: --robots: a robot appears twice in f1,f1"),
], ids=["none", "unknown", "twice"])
def test_a_pool_of_robots_not_the_configs_is_one_line(args, line):
    r = run_swarm("node", "pool", str(CONFIGS / "exp7.toml"), "--run", "r1", *args)
    assert r.returncode == 2
    assert r.stderr.strip().startswith(line) and len(r.stderr.strip().splitlines()) == 1
