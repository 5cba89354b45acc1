"""swarm.run(..., distributed=True): every role its own process, as swarm up, and the
same Result as the in-process run, bit for bit."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

import swarm
from tests.conftest import CONFIGS
from tests.integration.stuck import by_process, stacks_in_logs
from tests.results import checked_result
from tests.tiers import liveness_s


def test_a_distributed_run_is_the_in_process_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    here = swarm.run(CONFIGS / "exp7.toml", overrides={"apf.k_att": 0.6}, seed=2)
    there = swarm.run(CONFIGS / "exp7.toml", overrides={"apf.k_att": 0.6}, seed=2,
                      distributed=True)
    assert there.summary.mode == "distributed" and here.summary.mode == "in-process"
    assert there.succeeded == here.succeeded and there.summary.seed == 2
    assert there.robot_ids == here.robot_ids
    assert np.array_equal(there.trajectory, here.trajectory)
    assert np.array_equal(there.commands, here.commands, equal_nan=True)
    assert there.out_dir is None and list(tmp_path.iterdir()) == []  # its log is gone
    checked_result(there.summary.to_json_dict())


def _processes_of(launcher: int) -> list[int]:
    """The live processes a launcher's forkserver made (the forkserver, its nodes):
    those whose environment names it (``SWARM_LAUNCHER_PID``); zombies hold nothing."""
    mark = f"SWARM_LAUNCHER_PID={launcher}".encode()
    found = []
    for entry in Path("/proc").iterdir():
        try:
            if not entry.name.isdigit() or \
                    mark not in (entry / "environ").read_bytes().split(b"\0"):
                continue
            if (entry / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":
                found.append(int(entry.name))
        except OSError:
            continue
    return found


def _gone_within(launcher: int, limit_s: float) -> list[int]:
    """What is left of the launcher's processes once none is, or ``limit_s`` has gone
    by: the forkserver ends on its own after the launcher (its parent's death signal),
    so it may outlive the launcher's exit by a moment."""
    end = time.monotonic() + limit_s
    while (left := _processes_of(launcher)) and time.monotonic() < end:
        time.sleep(0.05)
    return left


def test_a_distributed_run_past_its_timeout_is_stopped_whole(tmp_path):
    import json

    from mcap.reader import make_reader

    out = tmp_path / "run"
    # f1 hangs at t = 0.5 s for 120 s of wall, and world waits 60 s before it parks it:
    # the run is inside its ticks, every process up, when the limit comes
    hang = {"faults.hangs": [{"robot": "f1", "at_s": 0.5, "wall_s": liveness_s(120.0)}],
            "sim.tick_deadline_s": liveness_s(60.0)}
    limit = liveness_s(10.0)
    with pytest.raises(swarm.RunTimeout, match="timeout_s = ") as err:
        swarm.run(CONFIGS / "exp7.toml", overrides=hang, distributed=True, out=out,
                  timeout_s=limit)
    pid = err.value.launcher_pid
    assert pid is not None and err.value.out_dir == out and str(out) in str(err.value)
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)  # reaped
    assert _gone_within(pid, liveness_s(10.0)) == []  # no node, no forkserver outlives it
    nodes = json.loads((out / "pids.json").read_text())
    assert {"world", "recorder", "leader", "f1"} <= set(nodes)
    # each process said where it was before it was stopped: f1 inside its hang
    where = by_process(stacks_in_logs(out))
    assert set(where) >= {"launcher", "world", "f1"}, where
    assert "\n  clock_loop (controller.py:" in where["f1"], where  # time.sleep: native
    assert "pump (distributed.py:" in where["launcher"], where
    with open(out / "run.mcap", "rb") as f:  # the log finished: its summary is there
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count > 0
    assert not (out / "result.json").exists()


def test_a_distributed_run_of_a_loaded_config_keeps_its_folder(tmp_path):
    config = swarm.load_config(CONFIGS / "exp1.toml", overrides={"sim.max_time_s": 10.0})
    out = tmp_path / "run"
    result = swarm.run(config, distributed=True, out=out)
    assert result.out_dir == out and (out / "run.mcap").exists()
    assert not result.completed and result.reason == "not converged after 10 s"
    assert result.summary.config.endswith("exp1.toml")  # the effective config, written
    assert swarm.load_config(out / "config.toml").sim.max_time_s == 10.0


def test_a_distributed_runs_own_metrics_are_the_in_process_ones(monkeypatch, tmp_path):
    from tests.conftest import ROOT

    monkeypatch.chdir(ROOT)  # world imports examples.my_metric from the current folder
    own = {"metrics.plugins": ["formation_rms", "examples.my_metric:closest_followers"]}
    here = swarm.run(CONFIGS / "exp7.toml", overrides=own)
    # kept, and bounded: a run that hangs fails here with its processes' logs in out
    try:
        there = swarm.run(CONFIGS / "exp7.toml", overrides=own, distributed=True,
                          out=tmp_path / "run", timeout_s=liveness_s(150.0))
    except swarm.RunTimeout as stuck:
        pytest.fail(f"{stuck}; where its processes were:\n"
                    f"{stacks_in_logs(tmp_path / 'run')}", pytrace=False)
    assert there.summary.metric_errors == {} and set(there.metrics) == {
        "formation_rms_m", "closest_followers_m", "closest_followers_t_s"}
    assert there.metrics == here.metrics  # world computed them from the same poses
