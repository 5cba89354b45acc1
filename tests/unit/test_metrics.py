"""The transient metrics against values computed by hand on small synthetic traces."""

from __future__ import annotations

import math

import pytest

from swarm.model.metrics import Metrics

DT = 0.5


def feed(errors_d: list[float], errors_a: list[float] | None = None,
         xs: list[float] | None = None, commands: list[tuple[float, float]] | None = None,
         band: float = 0.05, first_tick: int = 0) -> dict:
    m = Metrics(DT, band, band)
    errors_a = errors_a or [0.0] * len(errors_d)
    xs = xs or [0.0] * len(errors_d)
    for k, (e_d, e_a, x) in enumerate(zip(errors_d, errors_a, xs, strict=True)):
        tick = first_tick + k
        m.errors(tick, {"r": (x, 0.0, 0.0)}, {"r": (e_d, e_a)})
        if commands is not None and k < len(commands):
            m.applied({"r": commands[k]})
    return m.summary(first_tick + len(errors_d) - 1)


def test_settling_is_the_first_tick_of_the_last_stay_in_the_band():
    # out, in, out, in, in, in: settles at tick 3 -> 1.5 s
    s = feed([0.3, 0.04, 0.2, 0.03, 0.01, 0.02])["robots"]["r"]
    assert s["settling_time_s"] == pytest.approx(1.5)
    assert s["peak_error_after_settling_m"] == pytest.approx(0.03)  # max of .03 .01 .02
    assert s["iae_distance_m_s"] == pytest.approx((0.3 + 0.04 + 0.2 + 0.03 + 0.01 + 0.02) * DT)


def test_angle_out_of_band_counts_too():
    s = feed([0.0, 0.0, 0.0], errors_a=[0.0, 0.2, 0.0])["robots"]["r"]
    assert s["settling_time_s"] == pytest.approx(1.0)  # tick 2
    assert s["iae_angle_rad_s"] == pytest.approx(0.2 * DT)


def test_never_settled_when_out_at_the_end():
    out = feed([0.01, 0.01, 0.5])
    assert out["robots"]["r"]["settling_time_s"] is None
    assert out["robots"]["r"]["peak_error_after_settling_m"] is None
    assert out["time_to_formation_s"] is None


def test_in_the_band_from_the_first_tick_settles_at_its_first_tick():
    s = feed([0.01, 0.02], first_tick=4)["robots"]["r"]
    assert s["settling_time_s"] == pytest.approx(4 * DT)  # a robot that joined at tick 4


def test_path_length_and_control_effort():
    s = feed([0.1, 0.1, 0.1], xs=[0.0, 3.0, 7.0],
             commands=[(1.0, 2.0), (0.5, 0.0)])["robots"]["r"]
    assert s["path_length_m"] == pytest.approx(7.0)
    assert s["control_effort"] == pytest.approx((1 + 4) * DT + 0.25 * DT)


def test_time_to_formation_is_the_latest_settling():
    m = Metrics(DT)
    for k, (a, b) in enumerate([(0.5, 0.5), (0.0, 0.5), (0.0, 0.0), (0.0, 0.0)]):
        m.errors(k, {"a": (0, 0, 0), "b": (0, 0, 0)}, {"a": (a, 0.0), "b": (b, 0.0)})
    out = m.summary(3)
    assert out["robots"]["a"]["settling_time_s"] == pytest.approx(0.5)
    assert out["robots"]["b"]["settling_time_s"] == pytest.approx(1.0)
    assert out["time_to_formation_s"] == pytest.approx(1.0)


def test_exp7_metrics_are_in_the_outcome_and_consistent():
    from swarm.config import load_config, to_scenario
    from swarm.runner.inprocess import run_in_process
    from tests.conftest import CONFIGS

    cfg = load_config(CONFIGS / "exp7.toml")
    out = run_in_process(to_scenario(cfg), cfg.sim.seed, keep_trajectory=True)
    metrics = out.done["metrics"]
    traj = out.trajectory.as_array()
    for i, robot in enumerate(out.trajectory.robot_ids):
        r = metrics["robots"][robot]
        steps = traj[1:, i, :2] - traj[:-1, i, :2]
        assert r["path_length_m"] == pytest.approx(float(sum(math.hypot(*s) for s in steps)))
        assert r["settling_time_s"] is not None and r["settling_time_s"] <= out.sim_time_s
        assert 0 <= r["peak_error_after_settling_m"] <= 0.05
    assert metrics["time_to_formation_s"] == max(
        r["settling_time_s"] for r in metrics["robots"].values())
