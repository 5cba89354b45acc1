"""Faults in real distributed runs: determinism, robustness, staleness."""

from __future__ import annotations

import json

import pytest

from swarm.logs.compare import first_difference, lockstep_streams
from swarm.logs.perrobot import per_robot_messages
from swarm.logs.reader import RunLog
from swarm.logs.verify import verify
from swarm.runner.outputs import ACCURACY_M, ACCURACY_RAD
from tests.conftest import CONFIGS
from tests.integration.helpers import (
    NEAR_GOAL,
    config_variant,
    foxglove_view,
    load_result,
    run_swarm,
)

FAULTS = ("--latency", "0.1", "--dropout", "0.2", "--jitter", "0.02", "--seed", "11")


@pytest.fixture(scope="module")
def faulty_runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("faulty")
    cfg = str(CONFIGS / "exp7.toml")
    runs = {
        "a": run_swarm("up", cfg, *FAULTS, "--out", str(base / "a")),
        "b": run_swarm("up", cfg, *FAULTS, "--out", str(base / "b")),
        "inproc": run_swarm("up", cfg, *FAULTS, "--in-process", "--out", str(base / "inproc")),
        "other_seed": run_swarm("up", cfg, *FAULTS[:-1], "12", "--in-process", "--out",
                                str(base / "other_seed")),
    }
    return base, runs


def test_exp7_with_latency_and_dropout_completes_without_collision(faulty_runs):
    base, runs = faulty_runs
    assert runs["a"].returncode == 0, runs["a"].stdout + runs["a"].stderr
    result = load_result(base / "a")
    assert result["completed"] and result["collisions"] == []
    for robot in result["robots"]:
        assert robot["distance_error_m"] <= ACCURACY_M
        assert robot["angle_error_rad"] <= ACCURACY_RAD


def test_same_seed_same_faults_same_log_distributed_and_in_process(faulty_runs):
    base, runs = faulty_runs
    for name, r in runs.items():
        assert r.returncode == 0, r.stdout + r.stderr
        load_result(base / name)  # distributed and in-process, held to the schema
    assert first_difference(base / "a" / "run.mcap", base / "b" / "run.mcap") is None
    assert first_difference(base / "a" / "run.mcap", base / "inproc" / "run.mcap") is None
    assert verify(base / "a" / "run.mcap").missing is None  # a lossy network loses no log
    # and the seed matters: another seed, another fault pattern
    assert first_difference(base / "a" / "run.mcap", base / "other_seed" / "run.mcap")


def test_the_foxglove_channels_equal_the_in_process_runs(faulty_runs):
    # the recorder makes them from what it decoded of the bus (no second decode), the
    # in-process run from the bytes: the same JSON either way
    base, _ = faulty_runs
    distributed = foxglove_view(base / "a" / "run.mcap")
    assert len(distributed) == 6 and len(distributed["/foxglove/scene"]) > 100
    assert distributed == foxglove_view(base / "inproc" / "run.mcap")


def robot_messages(path, pattern):
    """A robot's ``pose/<robot>`` or ``cmd/<robot>`` messages, from the per-tick log."""
    with RunLog(path) as log:
        return [m.msg for m in per_robot_messages(log, pattern)]


def test_the_log_shows_what_the_network_did(faulty_runs):
    base, _ = faulty_runs
    cmds = robot_messages(base / "a" / "run.mcap", "*/cmd/f1")
    poses = robot_messages(base / "a" / "run.mcap", "*/pose/f1")
    dropped = sum(1 for c in cmds if c.get("rx", {}).get("dropped"))
    assert 0.1 < dropped / len(cmds) < 0.3  # 20 % dropout on world->f1
    lags = [c["tick"] - c["obs_tick"] for c in cmds if c["obs_tick"] >= 0]
    assert min(lags) >= 2  # 0.1 s ± 0.02 s of latency is 2 ticks or more
    held = [p for p in poses[1:] if p["cmd_tick"] < p["tick"] - 1]
    assert held, "with latency, world applies commands computed ticks ago"
    assert any(p.get("cmd_rx", {}).get("dropped") for p in poses)


def test_faults_off_changes_nothing(tmp_path):
    """Zero faults given explicitly: the log equals a run without a [faults] table."""
    cfg = str(config_variant(tmp_path, "exp3", NEAR_GOAL))  # converged at 19.85 s, not 50.8
    a = run_swarm("up", cfg, "--in-process", "--out", str(tmp_path / "plain"))
    b = run_swarm("up", cfg, "--latency", "0", "--dropout", "0", "--out", str(tmp_path / "zero"))
    assert a.returncode == 0 and b.returncode == 0
    assert load_result(tmp_path / "plain")["mode"] == "in-process"
    assert load_result(tmp_path / "zero")["mode"] == "distributed"
    assert first_difference(tmp_path / "plain" / "run.mcap", tmp_path / "zero" / "run.mcap") \
        is None


def test_a_dead_command_link_stops_that_robot_the_others_complete(tmp_path):
    doc = (CONFIGS / "exp7.toml").read_text()
    doc = doc.replace('name = "exp7"', 'name = "exp7-deadlink"')
    doc += ("\n[sim]\nmax_time_s = 60.0\n"  # the others converge near t = 52.55 s
            "[faults]\nstaleness_s = 0.5\n"
            '[faults.links."f2->world"]\ndropout = 1.0\nafter_s = 10.0\n')
    cfg = tmp_path / "deadlink.toml"
    cfg.write_text(doc)
    proc = run_swarm("up", str(cfg), "--out", str(tmp_path / "run"))
    assert proc.returncode == 1  # f2 never reaches its slot: not converged
    result = load_result(tmp_path / "run")
    assert not result["completed"] and result["collisions"] == []
    for robot in result["robots"]:
        if robot["id"] not in ("f2",):
            assert robot["distance_error_m"] <= ACCURACY_M, robot
            assert robot["angle_error_rad"] <= ACCURACY_RAD, robot
    stale = [e for e in result["events"] if e["kind"] == "stale"]
    assert [(e["robot"], e["stale"]) for e in stale] == [("f2", True)]
    # last command sent before 10 s is tick 199; stale once older than 0.5 s
    assert stale[0]["cmd_tick"] == 199 and abs(stale[0]["t"] - 10.5) < 0.051
    f2 = robot_messages(tmp_path / "run" / "run.mcap", "*/pose/f2")
    after = {(p["x"], p["y"], p["theta"]) for p in f2 if p["t"] > 10.6}
    assert len(after) == 1  # parked
    before = {(p["x"], p["y"]) for p in f2 if 10.0 <= p["t"] <= 10.5}
    assert len(before) > 1  # zero-order hold: it kept driving on its last command
    json.dumps(result)


def test_a_run_with_a_join_and_faults_is_the_in_process_log_byte_for_byte(tmp_path):
    """The clock, notes and cmds a tick, the recorder regrouping world's relay by tick
    (faults and a scheduled join included; ``[log] per_robot_max`` below the swarm's
    size: no Foxglove channel per robot)."""
    import tomllib

    import tomli_w

    from swarm.logs.export import export_csv

    doc = tomllib.loads((CONFIGS / "exp7.toml").read_text())
    doc.setdefault("sim", {})["max_time_s"] = 20.0
    doc["events"] = [{"at": 6.0, "join": {"id": "late", "start": [-2.5, 3.5, 0.0],
                                          "d": 2.5, "phi": -0.5236}}]
    doc["log"] = {"per_robot_max": 2}
    cfg = tmp_path / "per_tick.toml"
    cfg.write_text(tomli_w.dumps(doc))
    for name, extra in (("a", ()), ("inproc", ("--in-process",))):
        run_swarm("up", str(cfg), *FAULTS, *extra, "--out", str(tmp_path / name))
        load_result(tmp_path / name)  # there, and held to the schema
    a, inproc = tmp_path / "a" / "run.mcap", tmp_path / "inproc" / "run.mcap"
    streams = lockstep_streams(a)
    assert sorted(streams) == ["clock", "cmds", "notes"]
    assert len(streams["cmds"]) == len(streams["clock"]) == len(streams["notes"]) == 401
    assert first_difference(a, inproc) is None
    assert verify(a).missing is None  # world's relay regrouped by tick, the joiner's too
    _, rows = export_csv(a, tmp_path / "a.csv")  # the commands are read from the batches
    lines = (tmp_path / "a.csv").read_text().splitlines()[1:]
    assert rows == len(lines) and all(line.split(",")[6] for line in lines)
    cat = run_swarm("log", "cat", str(a), "--format", "ndjson")  # bin fields as JSON
    assert cat.returncode == 0, cat.stderr
    batch = next(json.loads(line) for line in cat.stdout.splitlines() if '"cmds"' in line)
    assert {"v_lin", "omega"} <= set(batch["message"]["cmds"][0][1])
