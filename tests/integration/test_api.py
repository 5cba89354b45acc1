"""swarm.run(..., distributed=True): every role its own process, as swarm up, and the
same Result as the in-process run, bit for bit."""

from __future__ import annotations

import numpy as np

import swarm
from tests.conftest import CONFIGS
from tests.results import checked_result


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


def test_a_distributed_run_of_a_loaded_config_keeps_its_folder(tmp_path):
    config = swarm.load_config(CONFIGS / "exp1.toml", overrides={"sim.max_time_s": 10.0})
    out = tmp_path / "run"
    result = swarm.run(config, distributed=True, out=out)
    assert result.out_dir == out and (out / "run.mcap").exists()
    assert not result.completed and result.reason == "not converged after 10 s"
    assert result.summary.config.endswith("exp1.toml")  # the effective config, written
    assert swarm.load_config(out / "config.toml").sim.max_time_s == 10.0


def test_a_distributed_runs_own_metrics_are_the_in_process_ones(monkeypatch):
    from tests.conftest import ROOT

    monkeypatch.chdir(ROOT)  # world imports examples.my_metric from the current folder
    own = {"metrics.plugins": ["formation_rms", "examples.my_metric:closest_followers"]}
    here = swarm.run(CONFIGS / "exp7.toml", overrides=own)
    there = swarm.run(CONFIGS / "exp7.toml", overrides=own, distributed=True)
    assert there.summary.metric_errors == {} and set(there.metrics) == {
        "formation_rms_m", "closest_followers_m", "closest_followers_t_s"}
    assert there.metrics == here.metrics  # world computed them from the same poses
