"""Pacing: simulated time at rate × wall time, on a fake clock (no timed assertion)."""

from __future__ import annotations

import pytest

from swarm import pacing


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0
        self.slept: list[float] = []

    def monotonic(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.slept.append(s)
        self.now += s


@pytest.fixture
def clock(monkeypatch):
    fake = FakeClock()
    monkeypatch.setattr(pacing.time, "monotonic", fake.monotonic)
    monkeypatch.setattr(pacing.time, "sleep", fake.sleep)
    return fake


def test_it_sleeps_until_wall_time_is_simulated_time_over_the_rate(clock):
    pace = pacing.Pacer(2.0)
    clock.now += 0.1  # the tick took 0.1 s of wall time
    pace(1.0)  # 1 s simulated at 2x: due at 0.5 s of wall time
    assert clock.slept == [pytest.approx(0.4)]
    clock.now += 0.7  # behind now: no sleep
    pace(1.05)
    assert len(clock.slept) == 1


@pytest.mark.parametrize("rate", [None, 0.0])
def test_no_rate_never_sleeps(clock, rate):
    pace = pacing.Pacer(rate)
    pace(1e6)
    assert clock.slept == []


def test_restart_counts_wall_time_from_then(clock):
    pace = pacing.Pacer(1.0)
    clock.now += 30.0  # a long start-up
    pace.restart()
    pace(0.5)
    assert clock.slept == [pytest.approx(0.5)]


def test_a_fork_is_paced_from_its_first_tick(clock):
    """A run forked at 25 s does not sleep 25 s at its first tick (rate 1)."""
    pace = pacing.Pacer(1.0, sim_t0=25.0)
    clock.now += 0.01
    pace(25.05)
    assert clock.slept == [pytest.approx(0.04)]
    pace.restart(40.0)
    pace(40.5)
    assert clock.slept[-1] == pytest.approx(0.5)
