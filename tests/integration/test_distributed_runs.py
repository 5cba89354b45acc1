"""The seven experiments as real distributed runs: processes on a real Zenoh bus."""

from __future__ import annotations

import math
from collections import defaultdict

import msgpack
import pytest
from mcap.reader import make_reader

from swarm.config import load_config
from swarm.logs.perrobot import per_robot_messages
from swarm.logs.reader import RunLog, iter_messages, read_metadata
from swarm.logs.verify import verify
from swarm.runner.outputs import ACCURACY_M, ACCURACY_RAD
from tests.conftest import CONFIGS, EXPERIMENTS
from tests.integration.helpers import (
    assert_poses_equal_in_process,
    load_result,
    pid_alive,
    run_swarm,
    start_swarm,
)
from tests.tiers import liveness_s


@pytest.fixture(scope="module")
def distributed(tmp_path_factory):
    """Run all seven, two at a time side by side (distinct run ids, free ports)."""
    base = tmp_path_factory.mktemp("runs")
    results = {}
    pending = list(EXPERIMENTS)
    while pending:
        batch, pending = pending[:2], pending[2:]
        procs = {n: start_swarm("up", str(CONFIGS / f"{n}.toml"), "--out", str(base / n))
                 for n in batch}
        for name, proc in procs.items():
            out, err = proc.communicate(timeout=liveness_s(180))
            results[name] = (proc.returncode, out, err, base / name)
    return results


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_distributed_run_meets_the_bar(name, distributed):
    rc, out, err, run_dir = distributed[name]
    assert rc == 0, f"{name}: exit {rc}\n{out}\n{err}"
    result = load_result(run_dir)
    assert result["mode"] == "distributed" and result["completed"] and not result["collisions"]
    cfg = load_config(CONFIGS / f"{name}.toml")
    assert result["sim_time_s"] <= cfg.paper.duration_s
    for robot in result["robots"]:
        assert robot["distance_error_m"] <= ACCURACY_M, robot
        assert robot["angle_error_rad"] <= ACCURACY_RAD, robot


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_pose_stream_equals_in_process_bit_for_bit(name, distributed):
    run_dir = distributed[name][3]
    assert_poses_equal_in_process(run_dir / "run.mcap", CONFIGS / f"{name}.toml")


@pytest.mark.parametrize("name", ["exp1", "exp7"])
def test_mcap_is_complete_and_consistent(name, distributed):
    run_dir = distributed[name][3]
    result = load_result(run_dir)
    ticks = result["ticks"]
    by_topic: dict[str, list] = defaultdict(list)
    for m in iter_messages(run_dir / "run.mcap"):
        by_topic[m.topic].append(m)
    run = result["run_id"]
    ids = [r["id"] for r in result["robots"]]
    expected = {f"swarm/{run}/{leaf}" for leaf in ("clock", "notes", "cmds", "path/leader",
                                                   "event/done")}
    assert expected <= set(by_topic), sorted(set(by_topic))
    assert not [t for t in by_topic if t.startswith(f"swarm/{run}/pose")]
    # what world published: ticks + 1 clocks and poses; every controller answered every
    # clock (the last one too, which world no longer needs), one cmds record a tick
    for leaf in ("clock", "notes", "cmds"):
        assert len(by_topic[f"swarm/{run}/{leaf}"]) == ticks + 1, leaf
    for k, m in enumerate(by_topic[f"swarm/{run}/cmds"]):
        assert m.msg["tick"] == k and [r for r, _ in m.msg["cmds"]] == ids
    for topic, msgs in by_topic.items():
        times = [m.log_time_ns for m in msgs]
        assert times == sorted(times), topic
        assert [m.sequence for m in msgs] == list(range(len(msgs))), topic
    with RunLog(run_dir / "run.mcap") as log:
        assert {c.compression for c in log.summary.chunk_indexes} == {"zstd"}
        for robot in result["robots"]:
            poses = list(per_robot_messages(log, f"*/pose/{robot['id']}"))
            assert len(poses) == ticks + 1
            last = poses[-1].msg
            assert [last["x"], last["y"], last["theta"]] == robot["final_pose"]
            assert math.isclose(last["t"], result["sim_time_s"])
    meta = read_metadata(run_dir / "run.mcap")
    assert meta["swarm"]["seed"] == "0" and meta["swarm"]["run"] == run
    assert meta["swarm"]["log_layout"] == "3"
    with open(run_dir / "run.mcap", "rb") as fh:  # the recorder wrote the clocks as planes
        held = [set(msgpack.unpackb(m.data)) for _s, ch, m in make_reader(fh).iter_messages()
                if ch.topic == f"swarm/{run}/clock"]
    assert len(held) == ticks + 1 and all("xyt_planes" in m for m in held)
    assert verify(run_dir / "run.mcap").missing is None  # done's counts, every tick
    assert result["counts"]["clock"] == ticks + 1
    assert "[leader]" in meta["config"]["toml"]


#: What a run that loses nothing must not report, in result.json or in its log.
LOSS_EVENTS = {"leave", "leader_lost", "process_exit", "restart", "rejoin", "stale"}


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_a_clean_run_ends_without_loss_events(name, distributed):
    """Processes that end with the run are no losses (issue 13): the log holds the
    start and done events only, result.json the start event only. Every controller
    stopped on world's ``lockstep/end``: none stopped for a world gone (what one that
    missed it does, after world's drain)."""
    run_dir = distributed[name][3]
    for log in sorted((run_dir / "logs").glob("*.log")):
        assert "stopped:" not in log.read_text(), (log.name, log.read_text()[-300:])
    result = load_result(run_dir)
    assert [e["kind"] for e in result["events"]] == ["start"]
    logged = [m.topic.rsplit("/", 1)[1] for m in iter_messages(run_dir / "run.mcap")
              if m.topic.startswith("swarm/") and "/event/" in m.topic]
    assert logged == ["start", "done"]
    assert not LOSS_EVENTS & set(logged)


def test_in_process_and_distributed_logs_hold_the_same_events(distributed, tmp_path):
    """Every bus message of the run, events and path included, byte for byte."""
    run_dir = distributed["exp7"][3]
    r = run_swarm("up", str(CONFIGS / "exp7.toml"), "--in-process", "--out",
                  str(tmp_path / "inproc"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert load_result(tmp_path / "inproc")["mode"] == "in-process"

    def bus(path):
        return sorted((m.topic.split("/", 2)[2], m.data) for m in iter_messages(path)
                      if m.topic.startswith("swarm/"))

    assert bus(run_dir / "run.mcap") == bus(tmp_path / "inproc" / "run.mcap")


def test_one_process_per_role_and_none_left(distributed):
    import json
    run_dir = distributed["exp7"][3]
    pids = json.loads((run_dir / "pids.json").read_text())
    roles = {"launcher", "world", "planner", "leader", "recorder", "f1", "f2", "f3", "f4"}
    assert set(pids) == roles
    assert len(set(pids.values())) == len(roles)
    assert not [name for name, pid in pids.items() if name != "launcher" and pid_alive(pid)]


def test_bad_rate_is_a_one_line_error(tmp_path):
    proc = run_swarm("up", str(CONFIGS / "exp1.toml"), "--rate", "fast", "--out",
                     str(tmp_path / "o"))
    assert proc.returncode == 2
    assert proc.stderr.strip() == "swarm: error: --rate: must be 'max' or a number > 0 " \
                                  "(got 'fast')"
    assert not (tmp_path / "o").exists()
