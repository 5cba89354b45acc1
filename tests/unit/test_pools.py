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


# -- a pool's step: every robot what it commands alone --------------------------------
FAULTS = {"latency_s": 0.1, "jitter_s": 0.04, "dropout": 0.15}


def test_a_pools_step_on_decoded_clocks_is_each_robot_alone():
    """64 followers of a 128-follower run, half with faulty links (their rows go through
    their own links, which hand them older clocks), the others seeing each clock as it
    comes, decoded as a pool gets it (a PoseTable): the commands and their network
    records are, tick by tick and bit for bit, those of the same followers each stepped
    alone on the run's poses. (Noise: tests/integration/test_pools.py.)"""
    import dataclasses

    import numpy as np

    from swarm.bus.codec import clock_msg
    from swarm.bus.messages import decode_clock
    from swarm.config import parse_config, to_scenario
    from swarm.model.runtime import follower_observer
    from swarm.nodes.pool import batch_pays, pool_step
    from swarm.runner.inprocess import run_in_process
    from swarm.runner.scenarios import grid_scenario

    doc = grid_scenario(128, seed=3)
    doc.update(faults={"links": {f"world->f{k}": FAULTS for k in range(1, 129, 2)}})
    sc = dataclasses.replace(to_scenario(parse_config(doc)), max_time_s=1.5)
    trajectory = run_in_process(sc, 5).trajectory
    ids, poses = trajectory.robot_ids, trajectory.as_array()
    robots = sc.follower_ids[:64]
    assert batch_pays(len(robots), len(ids)) and not batch_pays(4, len(ids))  # the kernel
    pool = pool_step([follower_observer(sc, r, 5) for r in robots])
    alone = [follower_observer(sc, r, 5) for r in robots]
    for tick in range(len(poses)):
        t = tick * sc.dt_s
        seen = {r: tuple(p) for r, p in zip(ids, poses[tick].tolist(), strict=True)}
        clock = decode_clock(clock_msg(tick, t, seen))
        got = pool(tick, t, clock.poses)
        want = [(c.robot, *c.step(tick, t, seen)) for c in alone]
        assert [(r, info) for r, _, info in got] == [(r, info) for r, _, info in want]
        commands = np.array([c for _, c, _ in got] + [c for _, c, _ in want])
        assert commands[:64].view(np.int64).tolist() == commands[64:].view(np.int64).tolist()
    assert any("rx" in info for _, _, info in got)
