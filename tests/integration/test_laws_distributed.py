"""Plug-in laws in a distributed run (docs/laws.md): a law from outside the package
(a module in a temporary folder on the processes' PYTHONPATH) on a chain of
references gives the in-process run's poses bit for bit, and a law that raises is
parked at the same tick in both, the run ending non-zero with result.json written."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import tomllib

import pytest
import tomli_w

from swarm.config import load_config, to_scenario
from swarm.runner.inprocess import run_in_process
from tests.conftest import CONFIGS
from tests.integration.helpers import (
    ROOT,
    assert_poses_equal_in_process,
    load_result,
    swarm_cmd,
    swarm_env,
)
from tests.tiers import liveness_s

LAW = textwrap.dedent("""
    import math

    class Chase:
        '''Drive at the slot, gain k; at tick `raise_at` (if given) raise.'''

        def __init__(self, *, robot_id, params):
            self.k = float(params.get("k", 0.5))
            self.raise_at = params.get("raise_at")

        def command(self, obs):
            if self.raise_at is not None and obs.tick >= self.raise_at:
                raise RuntimeError("the plug-in gave up")
            (x, y, th), (sx, sy) = obs.me, obs.slot
            rho = math.hypot(sx - x, sy - y)
            if rho < 0.005:
                return 0.0, 2.0 * math.remainder(obs.reference[2] - th, math.tau)
            err = math.remainder(math.atan2(sy - y, sx - x) - th, math.tau)
            return min(0.5, self.k * rho) * max(0.0, math.cos(err)), 2.0 * err
""")


@pytest.fixture
def outside(tmp_path, monkeypatch):
    """The law's folder, on this process's sys.path and the run's PYTHONPATH."""
    folder = tmp_path / "outside"
    folder.mkdir()
    (folder / "outside_law.py").write_text(LAW)
    monkeypatch.syspath_prepend(str(folder))
    yield folder
    sys.modules.pop("outside_law", None)


def write_config(tmp_path, extra_follower: dict | None = None):
    """The chain (each follower on the one before) with every follower on the outside
    law; ``extra_follower`` appended."""
    doc = tomllib.loads((CONFIGS / "chain.toml").read_text())
    doc["laws"] = {"default": "outside_law:Chase", "params": {"outside_law:Chase": {"k": 0.6}}}
    doc["world"]["obstacles"] = []  # the law goes straight at its slot: an open map
    if extra_follower is not None:
        doc["followers"].append(extra_follower)
    path = tmp_path / "chainplug.toml"
    path.write_text(tomli_w.dumps(doc))
    return path


def run_distributed(config, out, folder):
    env = {**swarm_env(), "PYTHONPATH": os.pathsep.join([str(folder), str(ROOT)])}
    return subprocess.run(swarm_cmd("up", str(config), "--out", str(out)), capture_output=True,
                          text=True, cwd=ROOT, env=env, timeout=liveness_s(300))


def test_an_outside_law_on_a_chain_equals_in_process_bit_for_bit(tmp_path, outside):
    config = write_config(tmp_path)
    done = run_distributed(config, tmp_path / "run", outside)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    result = load_result(tmp_path / "run")
    refs = {r["id"]: r.get("reference") for r in result["robots"]}
    assert refs == {"leader": None, "f1": "leader", "f2": "f1", "f3": "f2", "f4": "f3"}
    assert_poses_equal_in_process(tmp_path / "run" / "run.mcap", config)


def test_a_law_that_raises_is_parked_at_the_same_tick_distributed(tmp_path, outside):
    config = write_config(tmp_path, {"id": "bad", "start": [1.5, 3.0, 0.0], "d": 2.0,
                                     "phi": -0.8, "law_params": {"k": 0.6, "raise_at": 60}})
    done = run_distributed(config, tmp_path / "run", outside)
    assert done.returncode == 1, done.stdout[-2000:] + done.stderr[-2000:]
    result = load_result(tmp_path / "run")
    faults = [e for e in result["events"] if e["kind"] == "law_fault"]
    cfg = load_config(config)
    local = run_in_process(to_scenario(cfg), cfg.sim.seed, keep_trajectory=False)
    expected = [e for e in local.events if e["kind"] == "law_fault"]
    assert [(e["robot"], e["tick"], e["law"], e["reason"]) for e in faults] == \
        [(e["robot"], e["tick"], e["law"], e["reason"]) for e in expected] == \
        [("bad", 61, "outside_law:Chase", "raised RuntimeError: the plug-in gave up")]
    assert result["reason"] == local.reason
    assert result["reason"].startswith("converged, but parked: bad (law fault: ")
    assert_poses_equal_in_process(tmp_path / "run" / "run.mcap", config)
