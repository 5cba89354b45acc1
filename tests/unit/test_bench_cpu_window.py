"""The benchmarks' CPU window (tools/bench/bench_scale.py), by both of its callers' ways:
from a distributed run's typed result, and from the raw script's own figures
(bench_bus's raw side had passed a dict where a Result was read, and raised)."""

from __future__ import annotations

import pytest

from tools.bench.bench_scale import steady_cpu_of_run, steady_cpu_per_tick


def series(ticks_per_s: float, seconds: float, ms_a_tick: float) -> list:
    """CPU samples every 0.1 s of a world using ``ms_a_tick`` ms a tick."""
    return [(t / 10, {"world": t / 10 * ticks_per_s * ms_a_tick / 1e3})
            for t in range(int(seconds * 10) + 1)]


def test_the_window_of_the_raw_figures_gives_the_cpu_a_tick():
    got = steady_cpu_per_tick(series(1000.0, 5.0, 0.25), 0.0, 0.0, 5000, 1000.0,
                              lead_s=0.3, margin_s=0.3)
    assert got.keys() == {"world"} and got["world"] == pytest.approx(0.25)


def test_a_run_too_short_for_a_window_gives_nothing():
    assert steady_cpu_per_tick(series(1000.0, 1.0, 0.25), 0.0, 0.0, 1000, 1000.0) == {}


def test_the_window_of_a_distributed_result_is_the_same_window():
    from types import SimpleNamespace
    result = SimpleNamespace(startup_s=0.5, lockstep_ticks_per_s=1000.0, ticks=6000,
                             run_id="r")
    got = steady_cpu_of_run(series(1000.0, 7.0, 0.4), result, 0.0)
    assert got["world"] == pytest.approx(0.4)
    with pytest.raises(ValueError, match="not a distributed run"):
        steady_cpu_of_run([], SimpleNamespace(startup_s=None, lockstep_ticks_per_s=None,
                                              run_id="r", ticks=1), 0.0)
