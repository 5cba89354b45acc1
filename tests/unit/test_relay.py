"""World's relay of the commands it took in: cut into ``cmds`` messages that stay
under the payload limit, every command once, in order."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.bus.codec import cmds_msg
from swarm.bus.messages import MAX_PAYLOAD_BYTES, MAX_ROBOTS, decode_cmds
from swarm.nodes.world import MAX_CMD_BYTES, PHYSICAL_FACTOR, CmdKey, relay_batches, relay_cost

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
