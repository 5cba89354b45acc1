"""The recorder's per-tick ``cmds`` messages from world's relay (swarm/logs/batches.py)."""

from __future__ import annotations

import random

from hypothesis import given
from hypothesis import strategies as st

from swarm.bus import codec
from swarm.logs.batches import CommandBatches

ROBOTS = ["leader", "f1", "f2", "f10", "late"]


def cmd(robot: str, tick: int) -> bytes:
    return codec.cmd_msg(tick, tick * 0.05, 0.1, 0.0, {"obs_tick": tick})


def in_process_batch(tick: int, robots: list[str]) -> bytes:
    """What the in-process run writes for the tick: every command in the clock's order."""
    return codec.cmds_msg(tick, tick * 0.05, [(r, cmd(r, tick)) for r in robots])


@given(st.integers(0, 2**32), st.integers(1, 30))
def test_relayed_commands_in_any_order_and_grouping_give_the_in_process_batches(seed, ticks):
    """World relays tick k's commands as they came, after the clock of k + 1, in one or
    more messages, or some before it (a relay cut short by its size limit): at the
    clock of k + 2 tick k's batch is written, the in-process one."""
    rng = random.Random(seed)
    batches, written = CommandBatches(), []
    early: list[tuple[str, bytes]] = []
    late: list[tuple[str, bytes]] = []
    for tick in range(ticks + 1):
        for robot, data in early:  # relayed during the collect of tick - 1
            batches.add(robot, tick - 1, (tick - 1) * 0.05, data)
        written += batches.clock(tick, ROBOTS)
        if tick > 0:  # the relay after this clock: the rest of tick - 1's, shuffled
            for robot, data in late:
                batches.add(robot, tick - 1, (tick - 1) * 0.05, data)
        came = [(r, cmd(r, tick)) for r in ROBOTS]
        rng.shuffle(came)
        cut = rng.randrange(len(came) + 1)
        early, late = came[:cut], came[cut:]
    # the drain: the answers to the final clock, then the end of the run
    for robot, data in early + late:
        batches.add(robot, ticks, ticks * 0.05, data)
    written += batches.rest()
    assert [k for k, _t, _p in written] == list(range(ticks + 1))
    assert [p for _k, _t, p in written] == [in_process_batch(k, ROBOTS)
                                           for k in range(ticks + 1)]
    assert all(t == k * 0.05 for k, t, _p in written)


def test_a_batch_waits_for_the_clock_two_ticks_on_and_a_late_command_gets_its_own():
    batches = CommandBatches()
    assert batches.clock(0, ["leader", "f1"]) == []
    assert batches.clock(1, ["leader", "f1"]) == []
    batches.add("f1", 0, 0.0, cmd("f1", 0))
    batches.add("leader", 0, 0.0, cmd("leader", 0))
    assert batches.clock(1, ["leader", "f1"]) == []  # not yet due at tick 1
    due = batches.clock(2, ["leader", "f1"])
    assert due == [(0, 0.0, in_process_batch(0, ["leader", "f1"]))]
    batches.add("joiner", 0, 0.0, cmd("joiner", 0))  # a command world did not wait for
    late = batches.clock(3, ["leader", "f1", "joiner"])
    assert late == [(0, 0.0, codec.cmds_msg(0, 0.0, [("joiner", cmd("joiner", 0))]))]
    assert batches.rest() == []
