"""A real swarm: swarm32, every follower its own process, equals the in-process run.

The distributed run stops at t = 20 s (400 ticks: the scattered starts and their
first encounters) instead of running to convergence near t = 76 s: the property is
bit for bit equality of 33 processes, tick by tick, and a tick of 33 processes on two
cores is the suite's dearest. That swarm32 converges without collision is the
in-process run's to show (the same code, as the equality shows).
"""

from __future__ import annotations

from swarm.config import load_config, to_scenario
from swarm.runner.inprocess import run_in_process
from tests.conftest import CONFIGS
from tests.integration.helpers import (
    assert_poses_equal_in_process,
    config_variant,
    load_result,
    run_swarm,
)


def test_swarm32_distributed_equals_in_process_bit_for_bit(tmp_path):
    cfg = config_variant(tmp_path, "swarm32", {"sim.max_time_s": 20.0})
    run_dir = tmp_path / "run"
    r = run_swarm("up", str(cfg), "--out", str(run_dir), timeout=240)
    assert r.returncode == 1, r.stdout + r.stderr  # not converged: stopped at 20 s
    result = load_result(run_dir)
    assert len(result["robots"]) == 33 and not result["collisions"]
    assert result["reason"] == "not converged after 20 s" and result["ticks"] == 400
    assert_poses_equal_in_process(run_dir / "run.mcap", cfg, result["run_id"])


def test_swarm32_converges_without_collision():
    cfg = load_config(CONFIGS / "swarm32.toml")
    out = run_in_process(to_scenario(cfg), cfg.sim.seed, keep_trajectory=False)
    assert out.completed and out.world.collisions == [], out.reason
    assert len(out.world.poses) == 33
