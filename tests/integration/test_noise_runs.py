"""Robot-level noise in real distributed runs: as reproducible as the network faults.

A noisy run never meets the 0.01 m stop rule, so it runs to ``sim.max_time_s``: the
runs here stop at 30 s (600 ticks, the noise drawn from the first), not the 600 s of
the default, which showed the same thing twenty times over.
"""

from __future__ import annotations

import pytest

from swarm.logs.compare import first_difference
from tests.integration.helpers import config_variant, load_result, run_swarm

NOISE = ("--pose-noise", "0.01", "--seed", "4")


@pytest.fixture(scope="module")
def noisy_runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("noisy")
    cfg = str(config_variant(base, "exp7", {"sim.max_time_s": 30.0}))
    runs = {name: run_swarm("up", cfg, *args, "--out", str(base / name)) for name, args in (
        ("a", NOISE), ("b", NOISE), ("inproc", (*NOISE, "--in-process")),
        ("other_seed", ("--pose-noise", "0.01", "--seed", "5", "--in-process")),
        ("quiet", ("--in-process",)))}
    return base, runs


def test_same_seed_same_noise_same_poses_distributed_and_in_process(noisy_runs):
    base, runs = noisy_runs
    for name, r in runs.items():
        assert r.returncode in (0, 1), (name, r.stdout + r.stderr)
    assert first_difference(base / "a" / "run.mcap", base / "b" / "run.mcap") is None
    assert first_difference(base / "a" / "run.mcap", base / "inproc" / "run.mcap") is None
    assert first_difference(base / "inproc" / "run.mcap",
                            base / "other_seed" / "run.mcap") is not None
    assert first_difference(base / "inproc" / "run.mcap",
                            base / "quiet" / "run.mcap") is not None


def test_the_metrics_use_the_true_poses(noisy_runs):
    base, _runs = noisy_runs
    noisy, quiet = load_result(base / "a"), load_result(base / "quiet")
    for robot in noisy["robots"]:  # world's truth: finite, and the run still ends
        assert robot["distance_error_m"] is not None and robot["path_length_m"] > 0
    assert noisy["ticks"] != quiet["ticks"] or noisy["robots"] != quiet["robots"]
