"""`swarm sweep`: a small real grid, CSV and figure written, failures counted."""

from __future__ import annotations

import csv

from tests.conftest import CONFIGS
from tests.integration.helpers import config_variant, run_swarm


def test_small_sweep_writes_table_csv_and_figure(tmp_path):
    out = tmp_path / "sweep"
    # exp1 with its leader's goal before the wall: converged near t = 19 s, not 49 s
    cfg = config_variant(tmp_path, "exp1", {"leader.goal": [5.0, 6.5, 0.0]})
    proc = run_swarm("sweep", str(cfg), "--latency", "0,0.1",
                     "--dropout", "0", "--seeds", "2", "--jobs", "2", "--out", str(out),
                     timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = list(csv.DictReader((out / "sweep.csv").read_text().splitlines()))
    assert [(r["latency_s"], r["seed"]) for r in rows] == [
        ("0.0", "0"), ("0.0", "1"), ("0.1", "0"), ("0.1", "1")]
    assert all(r["completed"] == "True" for r in rows)
    # no faults: the seed cannot matter; with latency it does not have to either (no
    # random part), so both seeds agree exactly
    assert rows[0]["sim_time_s"] == rows[1]["sim_time_s"]
    summary = list(csv.DictReader((out / "summary.csv").read_text().splitlines()))
    assert [s["runs"] for s in summary] == ["2", "2"]
    png = (out / "sweep.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert "sweep: worst follower error" in proc.stdout


def test_sweep_rejects_bad_lists(tmp_path):
    proc = run_swarm("sweep", str(CONFIGS / "exp1.toml"), "--dropout", "0,1.5",
                     "--out", str(tmp_path / "s"))
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("swarm: error: --dropout: every value must be in "
                                   "[0.0, 1.0] (got '0,1.5')")
    assert not (tmp_path / "s").exists()


def test_a_run_that_hits_the_wall_clock_limit_is_reported_and_leaves_nothing(tmp_path):
    import json

    from tests.integration.helpers import still_alive_after

    out = tmp_path / "sweep"
    # a controller that hangs 60 s of wall at t = 0.5 s: the run cannot end before the
    # watchdog's 5 s deadline parks it, however fast the machine (plain exp1 once ended
    # inside the 1.5 s limit)
    slow = tmp_path / "exp1-hang.toml"
    slow.write_text((CONFIGS / "exp1.toml").read_text().replace('name = "exp1"',
                                                                'name = "exp1h"', 1)
                    + '\n[[faults.hangs]]\nrobot = "f1"\nat_s = 0.5\nwall_s = 60.0\n')
    proc = run_swarm("sweep", str(slow), "--latency", "0", "--dropout", "0",
                     "--seeds", "1", "--run-timeout", "1.5", "--out", str(out), timeout=120)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "run latency 0.0 dropout 0.0 seed 0 hit the wall-clock limit of 1.5 s" in \
        " ".join(proc.stdout.split())
    rows = list(csv.DictReader((out / "sweep.csv").read_text().splitlines()))
    assert [r["completed"] for r in rows] == ["False"]
    pids_file = out / "runs" / "lat0-drop0-seed0" / "pids.json"
    if pids_file.exists():  # the run got as far as starting its nodes
        pids = json.loads(pids_file.read_text())
        assert still_alive_after(pids, 5.0) == []


def test_a_sweep_will_not_overwrite_an_earlier_one(tmp_path):
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "sweep.csv").write_text("x\n")
    proc = run_swarm("sweep", str(CONFIGS / "exp1.toml"), "--out", str(out))
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f"swarm: error: --out: {out} holds an earlier sweep "
                                   "(sweep.csv); give --force to overwrite it, or another "
                                   "folder")


def test_sweep_refuses_a_value_no_run_would_take_before_it_starts(tmp_path):
    proc = run_swarm("sweep", str(CONFIGS / "exp1.toml"), "--latency", "0,inf",
                     "--out", str(tmp_path / "s"))
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("swarm: error: --latency: every value must be in")
    assert not (tmp_path / "s").exists()


def test_a_crashed_run_is_reported_with_what_it_said(tmp_path):
    """Each run's own one-line error is kept and printed beside its crash (here: a file
    where the runs' folder should be, so every run refuses its --out)."""
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "runs").write_text("in the way")
    proc = run_swarm("sweep", str(CONFIGS / "exp1.toml"), "--latency", "0", "--dropout", "0",
                     "--seeds", "1", "--out", str(out), timeout=120)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    said = " ".join(proc.stdout.split())
    assert "seed 0 crashed (exit 2): swarm: error: --out:" in said, said
    assert "which is not a folder" in said, said


def test_a_sweep_over_a_key_and_the_law_writes_their_columns_and_the_figure(tmp_path):
    out = tmp_path / "sweep"
    proc = run_swarm("sweep", str(CONFIGS / "exp1.toml"), "--set", "sim.max_time_s=60",
                     "--law", "apf,lphi", "--set", "apf.k_att=0.5,0.9", "--seeds", "1",
                     "--jobs", "2", "--in-process", "--out", str(out), timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = list(csv.DictReader((out / "sweep.csv").read_text().splitlines()))
    assert list(rows[0])[:9] == ["latency_s", "jitter_s", "dropout", "pose_noise_m", "law",
                                 "preset", "sim.max_time_s", "apf.k_att", "seed"]
    assert [(r["law"], r["apf.k_att"], r["sim.max_time_s"]) for r in rows] == [
        ("apf", "0.5", "60"), ("apf", "0.9", "60"), ("lphi", "0.5", "60"),
        ("lphi", "0.9", "60")]
    assert all(r["succeeded"] == "True" and r["exit_code"] == "0" for r in rows)
    assert rows[0]["sim_time_s"] != rows[1]["sim_time_s"]  # the gain is the apf's
    assert rows[2]["sim_time_s"] == rows[3]["sim_time_s"]  # and not lphi's
    summary = list(csv.DictReader((out / "summary.csv").read_text().splitlines()))
    assert [(s["law"], s["apf.k_att"], s["runs"]) for s in summary] == [
        ("apf", "0.5", "1"), ("apf", "0.9", "1"), ("lphi", "0.5", "1"), ("lphi", "0.9", "1")]
    png = (out / "sweep.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    table = " ".join(proc.stdout.split())
    assert "sweep: worst follower error" in table and "lphi" in table


def test_a_sweep_refuses_a_value_at_any_point_before_it_runs(tmp_path):
    proc = run_swarm("sweep", str(CONFIGS / "exp1.toml"), "--law", "apf,nope",
                     "--set", "apf.k_att=0.5", "--in-process", "--out", str(tmp_path / "s"))
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("swarm: error: --law: unknown law 'nope'")
    assert proc.stderr.strip().endswith("(at the grid point law=nope, apf.k_att=0.5)")
    assert proc.stdout == "" and not (tmp_path / "s").exists()
    proc = run_swarm("sweep", str(CONFIGS / "exp1.toml"), "--jobs", "0")
    assert (proc.returncode, proc.stderr.strip()) == (
        2, "swarm: error: --jobs: must be an integer >= 1 (got 0)")


def test_the_worker_pool_gives_the_rows_this_process_gives():
    import swarm

    axes = {("latency", "jitter"): [(0.0, 0.0), (0.1, 0.02)], "dropout": [0.0, 0.2],
            "sim.max_time_s": [60.0]}
    here = swarm.sweep(CONFIGS / "exp1.toml", axes, seeds=2)
    pool = swarm.sweep(CONFIGS / "exp1.toml", axes, seeds=2, jobs=2)
    assert pool.rows == here.rows
    # the seed draws the jitter and the losses: it changes a faulty run, not a clean one
    assert here.rows[0]["sim_time_s"] == here.rows[1]["sim_time_s"]
    assert here.rows[-2]["sim_time_s"] != here.rows[-1]["sim_time_s"]


def test_a_distributed_sweep_runs_the_config_the_in_process_one_checked():
    import swarm

    axes = {"law": ["lphi"], "apf.v_max": [0.5], "latency": [0.05], "sim.max_time_s": [60.0]}
    here = swarm.sweep(CONFIGS / "exp1.toml", axes)
    there = swarm.sweep(CONFIGS / "exp1.toml", axes, distributed=True)
    assert there.rows == here.rows
    assert here.rows[0]["succeeded"] and there.out_dir is None
