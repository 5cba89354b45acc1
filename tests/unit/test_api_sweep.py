"""swarm.sweep in this process (jobs=1: no process starts; the worker pool and the
distributed sweep are tests/integration/test_sweep.py)."""

from __future__ import annotations

import csv
import math

import pytest

import swarm
from swarm.runner.sweep.execute import TIMED_OUT
from tests.conftest import CONFIGS

EXP1 = CONFIGS / "exp1.toml"
AXES = {"law": ["apf", "lphi"], "apf.k_att": [0.5, 0.9]}


@pytest.fixture(scope="module")
def table(tmp_path_factory) -> swarm.SweepTable:
    return swarm.sweep(EXP1, AXES, out=tmp_path_factory.mktemp("sweep") / "s")


def test_the_package_gives_sweep_lazily():
    assert swarm.sweep is swarm.api.sweep and swarm.SweepTable is swarm.api.SweepTable


def test_a_row_per_run_in_the_grids_order_each_the_run_of_its_point(table):
    assert table.axes == ("law", "apf.k_att")
    assert [(r["law"], r["apf.k_att"], r["seed"]) for r in table.rows] == [
        ("apf", 0.5, 0), ("apf", 0.9, 0), ("lphi", 0.5, 0), ("lphi", 0.9, 0)]
    for row in table.rows:
        one = swarm.run(EXP1, law=row["law"], overrides={"apf.k_att": row["apf.k_att"]})
        follower = one.robots["f1"]
        assert (row["succeeded"], row["completed"], row["sim_time_s"]) == \
            (one.succeeded, one.completed, one.sim_time_s)
        assert row["max_distance_error_m"] == follower.distance_error_m
        assert row["follower_iae_m_s"] == follower.iae_distance_m_s
        assert row["time_to_formation_s"] == one.summary.time_to_formation_s
        assert row["min_separation_m"] == one.summary.min_separation_m
        assert (row["collisions"], row["exit_code"], row["reason"]) == (0, 0, "converged")
        assert (row["latency_s"], row["dropout"], row["preset"]) == (0.0, 0.0, "swarm")
    # the apf's gain changes the apf's run, not lphi's
    apf, lphi = table.rows[:2], table.rows[2:]
    assert apf[0]["sim_time_s"] != apf[1]["sim_time_s"]
    assert lphi[0]["sim_time_s"] == lphi[1]["sim_time_s"]


def test_its_folder_holds_the_csvs_the_figure_and_every_runs_result(table):
    out = table.out_dir
    assert out is not None
    rows = list(csv.DictReader((out / "sweep.csv").read_text().splitlines()))
    assert [(r["law"], r["apf.k_att"]) for r in rows] == [
        ("apf", "0.5"), ("apf", "0.9"), ("lphi", "0.5"), ("lphi", "0.9")]
    summary = list(csv.DictReader((out / "summary.csv").read_text().splitlines()))
    assert [(s["law"], s["apf.k_att"], s["runs"], s["succeeded"]) for s in summary] == [
        ("apf", "0.5", "1", "1"), ("apf", "0.9", "1", "1"), ("lphi", "0.5", "1", "1"),
        ("lphi", "0.9", "1", "1")]
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    runs = sorted(p.name for p in (out / "runs").iterdir())
    assert runs == ["apf-apf.k_att=0.5-seed0", "apf-apf.k_att=0.9-seed0",
                    "lphi-apf.k_att=0.5-seed0", "lphi-apf.k_att=0.9-seed0"]
    assert (out / "runs" / runs[0] / "result.json").is_file()
    copy = out / "again.csv"
    table.to_csv(copy)
    assert copy.read_text() == (out / "sweep.csv").read_text()
    frame = table.to_frame()
    assert list(frame.columns) == list(table.rows[0]) and len(frame) == 4


def test_without_a_folder_nothing_is_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    t = swarm.sweep(EXP1, {"sim.max_time_s": [2.0]}, seeds=2)
    assert [r["seed"] for r in t.rows] == [0, 1] and t.out_dir is None
    assert not t.rows[0]["completed"] and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("kwargs", "said"), [
    ({"jobs": 0}, "jobs: must be an integer >= 1 (got 0)"),
    ({"seeds": 0}, "seeds: must be an integer >= 1 (got 0)"),
    ({"seeds": 1.5}, "seeds: must be an integer >= 1 (got 1.5)"),
    ({"run_timeout_s": 0}, "run_timeout_s: must be > 0 (got 0)"),
    ({"x": "dropout"}, "x: 'dropout' is no axis of this sweep (its axes: law, apf.k_att)"),
    ({"axes": {"latancy": [0.1]}}, "axes: latancy: unknown key (at the grid point "
                                   "latancy=0.1)"),
    ({"axes": {"law": ["apf"], "apf.k_att": [0.5, 0]}},
     "axes: apf.k_att: Input should be greater than 0 (at the grid point law=apf, "
     "apf.k_att=0)"),
])
def test_bad_input_is_one_line_before_anything_runs_or_is_written(tmp_path, kwargs, said):
    axes = kwargs.pop("axes", AXES)
    with pytest.raises(swarm.ConfigError) as exc:
        swarm.sweep(EXP1, axes, out=tmp_path / "s", **kwargs)
    assert str(exc.value) == said
    assert not (tmp_path / "s").exists()


def test_an_earlier_sweeps_folder_is_refused(table):
    with pytest.raises(swarm.ConfigError, match="holds an earlier sweep"):
        swarm.sweep(EXP1, AXES, out=table.out_dir)


def test_a_run_past_the_wall_clock_limit_is_stopped_and_its_row_says_so():
    t = swarm.sweep(EXP1, {"law": ["apf"]}, run_timeout_s=1e-9)
    (row,) = t.rows
    assert row["exit_code"] == TIMED_OUT and not row["succeeded"]
    assert math.isnan(row["sim_time_s"]) and row["reason"] == "no result"


def test_a_run_that_cannot_write_its_folder_is_a_row_not_an_end(tmp_path):
    out = tmp_path / "s"
    out.mkdir()
    (out / "runs").write_text("in the way")
    t = swarm.sweep(EXP1, {"law": ["apf", "lphi"]}, out=out)
    assert [r["exit_code"] for r in t.rows] == [2, 2]
    assert (out / "sweep.csv").is_file()


def test_a_row_holds_the_worst_followers_error_and_the_mean_of_their_iae():
    config = swarm.load_config(CONFIGS / "exp3.toml", {"sim.max_time_s": 10.0})
    (row,) = swarm.sweep(config, {}).rows
    followers = [r for r in swarm.run(config).summary.robots if r.role == "follower"]
    assert len(followers) == 2
    errors = [f.distance_error_m for f in followers]
    iae = [f.iae_distance_m_s for f in followers]
    assert errors[0] != errors[1] and iae[0] != iae[1]
    assert row["max_distance_error_m"] == max(errors)
    assert row["follower_iae_m_s"] == pytest.approx((iae[0] + iae[1]) / 2, rel=1e-15)


def test_a_loaded_config_sweeps_too():
    cfg = swarm.load_config(EXP1, {"sim.max_time_s": 3.0})
    t = swarm.sweep(cfg, {("latency", "jitter"): [(0.0, 0.0), (0.1, 0.02)]})
    assert [(r["latency_s"], r["jitter_s"], r["sim_time_s"]) for r in t.rows] == [
        (0.0, 0.0, pytest.approx(3.0)), (0.1, 0.02, pytest.approx(3.0))]
    assert t.axes == ("latency_s", "jitter_s")
