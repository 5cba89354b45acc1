"""The paper's seven experiments, in-process: the model issue's accuracy bar."""

import pytest

from swarm.config import load_config, to_scenario
from swarm.runner.inprocess import run_in_process
from swarm.runner.outputs import ACCURACY_M, ACCURACY_RAD, errors_of
from tests.conftest import CONFIGS, EXPERIMENTS


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_experiment_converges_within_bar_without_collision(name):
    cfg = load_config(CONFIGS / f"{name}.toml")
    out = run_in_process(to_scenario(cfg), cfg.sim.seed, keep_trajectory=False)
    assert out.completed, f"{name} did not converge in {cfg.sim.max_time_s} s"
    assert out.world.collisions == []
    assert out.world.min_separation > 2 * cfg.world.robot_radius
    assert out.world.min_clearance > 0
    for rid, (dist, ang) in errors_of(to_scenario(cfg), out.world.poses).items():
        assert dist <= ACCURACY_M, (rid, dist)
        assert ang <= ACCURACY_RAD, (rid, ang)
    assert out.sim_time_s <= cfg.paper.duration_s


def test_same_config_same_trajectory():
    cfg = load_config(CONFIGS / "exp7.toml")
    a = run_in_process(to_scenario(cfg), cfg.sim.seed).trajectory.as_array()
    b = run_in_process(to_scenario(cfg), cfg.sim.seed).trajectory.as_array()
    assert a.shape == b.shape and (a == b).all()
