"""A real swarm: swarm32, every follower its own process, equals the in-process run."""

from __future__ import annotations

import numpy as np

from swarm.config import load_config, to_scenario
from swarm.logs.reader import iter_messages
from swarm.run.inprocess import run_in_process
from tests.conftest import CONFIGS
from tests.integration.helpers import load_result, run_swarm


def test_swarm32_distributed_equals_in_process_bit_for_bit(tmp_path):
    run_dir = tmp_path / "run"
    r = run_swarm("up", str(CONFIGS / "swarm32.toml"), "--out", str(run_dir), timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    result = load_result(run_dir)
    assert len(result["robots"]) == 33 and result["completed"] and not result["collisions"]
    cfg = load_config(CONFIGS / "swarm32.toml")
    reference = run_in_process(to_scenario(cfg), cfg.sim.seed).trajectory
    clocks = [m.msg for m in iter_messages(run_dir / "run.mcap")
              if m.topic == f"swarm/{result['run_id']}/clock"]
    streamed = np.array([[c["poses"][rid] for rid in reference.robot_ids] for c in clocks])
    assert streamed.shape == reference.as_array().shape
    assert (streamed == reference.as_array()).all()
