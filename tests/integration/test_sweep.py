"""`swarm sweep`: a small real grid, CSV and figure written, failures counted."""

from __future__ import annotations

import csv

from tests.conftest import CONFIGS
from tests.integration.helpers import run_swarm


def test_small_sweep_writes_table_csv_and_figure(tmp_path):
    out = tmp_path / "sweep"
    proc = run_swarm("sweep", str(CONFIGS / "exp1.toml"), "--latency", "0,0.1",
                     "--dropout", "0", "--seeds", "2", "--jobs", "2", "--out", str(out),
                     timeout=300)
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
