"""World's relay of the commands it took in: cut into ``cmds`` messages that stay
under the payload limit, every command once, in order; in the tick's ``poses`` when it
fits there."""

from __future__ import annotations

from hypothesis import assume, given, settings
from hypothesis import strategies as st

from swarm.bus.codec import cmd_msg, cmds_msg, poses_bytes_max, poses_msg
from swarm.bus.messages import MAX_PAYLOAD_BYTES, MAX_ROBOTS, decode_cmds, decode_poses
from swarm.nodes.world import (
    MAX_CMD_BYTES,
    PHYSICAL_FACTOR,
    POSES_RELAY_MAX,
    CmdKey,
    relay_batches,
    relay_cost,
    relay_rides,
)

ids = st.from_regex(r"[A-Za-z0-9_]{1,64}", fullmatch=True)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(ids, st.integers(0, MAX_CMD_BYTES)), max_size=400))
def test_every_command_once_in_order_and_every_message_under_the_limit(shape):
    entries = [(robot, bytes([k % 251]) * size) for k, (robot, size) in enumerate(shape)]
    batches = relay_batches(entries)
    assert [e for b in batches for e in b] == entries
    assert all(batches)
    for batch in batches:
        data = cmds_msg(2**53, 1e9, batch, True)
        assert len(data) <= MAX_PAYLOAD_BYTES
        assert list(decode_cmds(data).cmds) == batch


def test_the_worst_case_is_split_by_bytes_and_by_count():
    biggest = [("r" * 64, b"x" * MAX_CMD_BYTES)] * 300  # 1.2 MiB of commands
    assert len(relay_batches(biggest)) == 3
    for batch in relay_batches(biggest):
        assert len(cmds_msg(0, 0.0, batch)) <= MAX_PAYLOAD_BYTES
    many = [("f1", b"")] * (MAX_ROBOTS + 1)
    assert [len(b) for b in relay_batches(many)] == [MAX_ROBOTS, 1]


@given(ids, st.binary(max_size=200), st.floats(0.1, 10.0), st.floats(0.1, 10.0))
def test_what_world_keeps_of_a_command_key_is_what_it_would_work_out(robot, data, v_max,
                                                                     w_max):
    """A command's kind, bounds and relay cost, kept by key: the same as worked out."""
    key = CmdKey.of(robot, v_max, w_max)
    assert key.robot == robot and key.kind == f"cmd/{robot}"
    assert (key.v_bound_mps, key.omega_bound_radps) == (PHYSICAL_FACTOR * v_max,
                                                        PHYSICAL_FACTOR * w_max)
    assert len(data) + key.relay_bytes == relay_cost(robot, data)


notes = st.fixed_dictionaries({}, optional={
    "cmd_tick": st.integers(-1, 2**53), "stale": st.booleans(), "parked": st.booleans(),
    "cmd_rx": st.fixed_dictionaries({"dropped": st.booleans(),
                                     "delay": st.floats(0.0, 1e300)})})
values = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(ids, st.tuples(values, values, values, notes), max_size=120),
       st.lists(st.tuples(ids, st.integers(0, MAX_CMD_BYTES // 8)), min_size=1, max_size=40),
       st.integers(0, 2**53), st.floats(0.0, 1e300))
def test_a_relay_that_rides_in_poses_keeps_it_within_a_low_latency_message(robots, shape,
                                                                          tick, t):
    """World puts its relay in the tick's ``poses`` only when ``poses`` with it is sure to
    stay within POSES_RELAY_MAX (what a low-latency link carries), whatever the poses'
    values and notes; the relay comes back as it went."""
    relay = [(robot, bytes([k % 251]) * size) for k, (robot, size) in enumerate(shape)]
    poses = {r: (x, y, th) for r, (x, y, th, _n) in robots.items()}
    note = {r: {**n, "cmd_tick": min(n["cmd_tick"], tick)} if "cmd_tick" in n else n
            for r, (*_p, n) in robots.items() if n}
    assume(relay_rides(poses_bytes_max(list(poses)), sum(relay_cost(r, d) for r, d in relay)))
    data = poses_msg(tick, t, poses, note, relay)
    assert len(data) <= POSES_RELAY_MAX
    assert decode_poses(data).cmds == tuple(relay)


def test_exp7s_relay_rides_in_poses_and_a_thousand_robots_relay_does_not():
    """At exp7's five robots the commands ride in ``poses`` (one message a tick); at
    1,000 robots ``poses`` alone may be larger than a low-latency message, and world
    puts them on ``cmds`` after it."""
    cmd = cmd_msg(2**53, 1e300, 1.0, 1.0, {"obs_tick": 2**53,
                                           "rx": {"dropped": True, "delay": 1.0}})
    five = ["leader", "f1", "f2", "f3", "f4"]
    assert relay_rides(poses_bytes_max(five), sum(relay_cost(r, cmd) for r in five))
    many = ["leader"] + [f"f{k}" for k in range(1, 1000)]
    assert not relay_rides(poses_bytes_max(many), relay_cost("f1", cmd))
