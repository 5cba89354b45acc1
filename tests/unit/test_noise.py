"""Noise models: deterministic draws, the right spread, a differential drive's limits."""

from __future__ import annotations

import math
import statistics

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarm.config import load_config, to_scenario, with_fault_overrides, with_overrides
from swarm.model.noise import DiffDrive, NoiseSpec, actuate, normals, observe
from swarm.runner.inprocess import run_in_process
from tests.conftest import CONFIGS


def test_draws_are_pure_functions_of_their_keys():
    assert normals(4, "obs", "f1", 10, "leader") == normals(4, "obs", "f1", 10, "leader")
    assert normals(4, "obs", "f1", 10, "leader") != normals(5, "obs", "f1", 10, "leader")
    assert normals(4, "obs", "f1", 10, "leader") != normals(4, "obs", "f2", 10, "leader")


def test_draws_are_standard_normal():
    xs = [v for k in range(6000) for v in normals(1, "t", k)]
    mean, sd = statistics.fmean(xs), statistics.pstdev(xs)
    assert abs(mean) < 4 / math.sqrt(len(xs)) and abs(sd - 1) < 0.03


def test_observation_noise_has_its_sigma_and_zero_is_the_truth():
    poses = {"leader": (1.0, 2.0, 0.5), "f1": (0.0, 0.0, -3.1)}
    assert observe(poses, "f1", 7, 0, NoiseSpec()) == poses
    spec = NoiseSpec(pose_sigma_m=0.05, heading_sigma_rad=0.1)
    dx = [observe(poses, "f1", k, 0, spec)["leader"][0] - 1.0 for k in range(4000)]
    assert abs(statistics.pstdev(dx) - 0.05) < 0.005
    wrapped = observe(poses, "f1", 3, 0, spec)["f1"][2]
    assert -math.pi < wrapped <= math.pi


def test_actuator_noise_has_its_sigma():
    spec = NoiseSpec(v_sigma_mps=0.02, omega_sigma_radps=0.1)
    vs = [actuate("f1", k, 0.3, 0.0, 2, spec)[0] - 0.3 for k in range(4000)]
    assert abs(statistics.pstdev(vs) - 0.02) < 0.002


def test_diff_drive_saturates_each_wheel():
    drive = DiffDrive(wheel_base_m=0.3, max_wheel_speed_mps=0.25)
    assert drive.limit(0.2, 0.0) == (0.2, 0.0)
    v, w = drive.limit(0.0, 3.0)  # wheels ∓0.45 m/s: both saturate at 0.25
    assert v == pytest.approx(0.0) and w == pytest.approx(0.5 / 0.3)
    v, w = drive.limit(0.2, 1.0)  # left 0.05, right 0.35 -> 0.25
    assert v == pytest.approx(0.15) and w == pytest.approx(0.2 / 0.3)


@given(st.floats(-2, 2), st.floats(-10, 10))
def test_diff_drive_never_exceeds_the_wheel_speed(v, w):
    drive = DiffDrive(0.3, 0.25)
    lv, lw = drive.limit(v, w)
    for wheel in (lv - lw * 0.15, lv + lw * 0.15):
        assert abs(wheel) <= 0.25 + 1e-12


def test_noise_is_reproducible_in_process_and_another_seed_differs():
    cfg = load_config(CONFIGS / "exp7.toml")

    def run(seed: int):
        # 30 s of it: a noisy run never meets the stop rule, and would go on to 600 s
        c = with_overrides(with_fault_overrides(cfg, pose_noise=0.01, seed=seed),
                           {"sim.max_time_s": 30.0})
        return run_in_process(to_scenario(c), c.sim.seed).trajectory.as_array()

    a, b, other = run(4), run(4), run(5)
    assert a.shape == b.shape and (a == b).all()
    assert a.shape != other.shape or not (a == other).all()
