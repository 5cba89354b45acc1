"""Distributed forks: ``swarm up --from FILE --at T`` with every process restored.

A distributed exp7 with faults and noise (a snapshot every second) is forked at 6.4 s,
distributed and in-process: with nothing changed, each fork's messages from the
snapshot's tick on are the parent's, byte for byte, and both logs verify whole; the
distributed fork's processes each started from their own file of the snapshot.
"""

from __future__ import annotations

import pytest

from swarm.logs.verify import verify
from tests.conftest import CONFIGS
from tests.integration.helpers import load_result, run_swarm
from tests.unit.test_fork import SETS, bus_from

TICK = 120  # the snapshot at or before 6.4 s (every second at dt = 0.05 s)


@pytest.fixture(scope="module")
def parent(tmp_path_factory):
    out = tmp_path_factory.mktemp("parent") / "run"
    r = run_swarm("up", str(CONFIGS / "exp7.toml"), "--out", str(out),
                  *(a for s in SETS for a in ("--set", s)))
    assert r.returncode in (0, 1), r.stdout + r.stderr
    assert load_result(out)["mode"] == "distributed"
    return out / "run.mcap"


@pytest.mark.parametrize("mode", ["distributed", "in-process"])
def test_a_fork_of_a_distributed_run_is_the_run_from_its_tick_on(mode, parent, tmp_path):
    out = tmp_path / "fork"
    extra = ["--in-process"] if mode == "in-process" else []
    r = run_swarm("up", "--from", str(parent), "--at", "6.4", "--out", str(out), *extra)
    assert r.returncode in (0, 1), r.stdout + r.stderr
    assert f"at tick {TICK}" in r.stdout
    result = load_result(out)
    assert result["mode"] == mode and result["parent"]["tick"] == TICK
    assert result["changes"] == [] and result["counts"] == load_result(parent.parent)["counts"]
    expected = [m for m in bus_from(parent, TICK) if m[0] != "event/start"]
    assert bus_from(out / "run.mcap", TICK) == expected
    assert verify(parent).missing is None
    assert verify(out / "run.mcap").missing is None
    if mode == "distributed":
        restored = sorted(p.stem for p in (out / "restore").iterdir())
        assert restored == ["f1", "f2", "f3", "f4", "leader", "world"]
        assert not result["rejected_total"]


def test_a_distributed_fork_with_a_change_is_a_new_run(parent, tmp_path):
    out = tmp_path / "fork"
    r = run_swarm("up", "--from", str(parent), "--at", "6.4", "--out", str(out),
                  "--set", "apf.k_att=0.9")
    assert r.returncode in (0, 1), r.stdout + r.stderr
    result = load_result(out)
    assert result["changes"] == ["--set apf.k_att=0.9"]
    assert bus_from(out / "run.mcap", TICK) != bus_from(parent, TICK)
    assert verify(out / "run.mcap").missing is None
