"""Which followers share a process (swarm/runner/pools.py)."""

from __future__ import annotations

import pytest

from swarm.config import ConfigError
from swarm.runner.pools import parse_robots_per_process, plan_pools


def test_pools_are_consecutive_robots_the_last_one_smaller():
    robots = [f"f{k}" for k in range(1, 34)]
    pools = plan_pools(robots, 8)
    assert list(pools) == ["pool1", "pool2", "pool3", "pool4", "pool5"]
    assert [len(p) for p in pools.values()] == [8, 8, 8, 8, 1]
    assert [r for p in pools.values() for r in p] == robots
    assert plan_pools(robots, 33) == {"pool1": tuple(robots)}
    assert plan_pools(robots, 100) == {"pool1": tuple(robots)}


def test_one_robot_a_process_makes_no_pools():
    assert plan_pools(["f1", "f2"], 1) == {}
    assert plan_pools([], 4) == {}
    with pytest.raises(ValueError):
        plan_pools(["f1"], 0)


def test_a_pool_never_takes_a_name_the_run_has():
    pools = plan_pools(["pool2", "f1", "f2"], 2, taken=["leader", "pool2", "f1", "f2"])
    assert list(pools) == ["pool_1", "pool_2"]
    assert list(plan_pools(["a", "b"], 1 + 1, taken=["pool_1", "pool1"])) == ["pool__1"]


@pytest.mark.parametrize("text", ["0", "-1", "1.5", "", "many"])
def test_a_pool_size_is_a_whole_number_of_one_or_more(text):
    with pytest.raises(ConfigError, match="--robots-per-process: must be a whole number"):
        parse_robots_per_process(text)
    assert parse_robots_per_process("64") == 64
