"""A real swarm: swarm32, every follower its own process, equals the in-process run."""

from __future__ import annotations

from tests.conftest import CONFIGS
from tests.integration.helpers import assert_poses_equal_in_process, load_result, run_swarm


def test_swarm32_distributed_equals_in_process_bit_for_bit(tmp_path):
    run_dir = tmp_path / "run"
    r = run_swarm("up", str(CONFIGS / "swarm32.toml"), "--out", str(run_dir), timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    result = load_result(run_dir)
    assert len(result["robots"]) == 33 and result["completed"] and not result["collisions"]
    assert_poses_equal_in_process(run_dir / "run.mcap", CONFIGS / "swarm32.toml",
                                  result["run_id"])
