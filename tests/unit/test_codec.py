import math

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarm.bus.codec import (
    SCHEMA_VERSION,
    CodecError,
    clock_msg,
    cmd_msg,
    cmds_msg,
    decode,
    encode,
    largest_tick_bytes,
    pose_msg,
    poses_msg,
)

floats = st.floats(allow_nan=False, allow_infinity=False, width=64)
ids = st.text(alphabet="abcdefghij0123456789_", min_size=1, max_size=8)


@given(st.integers(0, 2**40), floats, floats, floats, floats)
def test_pose_roundtrip_is_exact(tick, t, x, y, theta):
    m = decode(pose_msg(tick, t, (x, y, theta), {"cmd_tick": tick - 1}))
    assert (m["tick"], m["t"], m["x"], m["y"], m["theta"]) == (tick, t, x, y, theta)
    assert m["cmd_tick"] == tick - 1 and m["_v"] == SCHEMA_VERSION


@given(st.integers(0, 2**40), floats, floats, floats,
       st.fixed_dictionaries({}, optional={"obs_tick": st.integers(-1, 10**6),
                                           "rx": st.fixed_dictionaries(
                                               {"dropped": st.booleans(), "delay": floats})}))
def test_cmd_roundtrip_is_exact(tick, t, v, w, info):
    m = decode(cmd_msg(tick, t, v, w, info))
    assert (m["tick"], m["t"], m["v_lin"], m["omega"]) == (tick, t, v, w)
    for k, val in info.items():
        assert m[k] == val


@given(st.integers(0, 2**40), floats, st.dictionaries(ids, st.tuples(floats, floats, floats),
                                                      max_size=70))
def test_clock_roundtrip_keeps_every_pose_bit_for_bit(tick, t, poses):
    m = decode(clock_msg(tick, t, poses))
    assert {r: tuple(p) for r, p in m["poses"].items()} == poses
    for r, p in poses.items():
        assert all(math.copysign(1, a) == math.copysign(1, b) for a, b in zip(m["poses"][r], p,
                                                                                strict=True))


notes = st.fixed_dictionaries({}, optional={
    "cmd_tick": st.integers(-1, 2**53), "stale": st.booleans(), "parked": st.booleans(),
    "cmd_rx": st.fixed_dictionaries({"dropped": st.booleans(), "delay": floats})})
cmd_infos = st.fixed_dictionaries({}, optional={
    "obs_tick": st.integers(-1, 2**53),
    "rx": st.fixed_dictionaries({"dropped": st.booleans(), "delay": floats})})


@given(st.integers(0, 2**53), floats, st.dictionaries(
    st.text(alphabet="abcdefghij0123456789_", min_size=1, max_size=64),
    st.tuples(st.tuples(floats, floats, floats), notes, floats, floats, cmd_infos),
    max_size=30), st.booleans())
def test_no_message_world_puts_in_a_tick_is_longer_than_the_bound(tick, t, robots, last):
    """What the launcher and world hold a low-latency link's messages to: the clock,
    ``poses`` and ``cmds`` of any tick up to messages.MAX_TICK, any time, poses, notes
    and commands (fails if the bound takes a short tick or leaves a note's field out)."""
    poses = {r: p for r, (p, *_rest) in robots.items()}
    cmds = [(r, cmd_msg(tick, t, v, w, info)) for r, (_p, _n, v, w, info) in robots.items()]
    bound = largest_tick_bytes(list(robots))
    assert len(clock_msg(tick, t, poses)) <= bound
    assert len(poses_msg(tick, t, poses, {r: n for r, (_p, n, *_) in robots.items()})) <= bound
    assert len(cmds_msg(tick, t, cmds, last)) <= bound


@given(st.integers(0, 2**40), floats, st.dictionaries(ids, st.tuples(floats, floats, floats),
                                                      max_size=20))
def test_a_packed_clock_reads_as_the_clock_of_before_and_an_old_log_still_reads(tick, t, poses):
    """The log tools read clocks with decode: a packed one gives the map of the layout
    before, and a clock of that layout (an old log's) is read as it is."""
    old = encode({"tick": tick, "t": t, "poses": {r: list(p) for r, p in poses.items()}})
    assert decode(clock_msg(tick, t, poses)) == decode(old)
    assert msgpack.packb(decode(clock_msg(tick, t, poses)), use_bin_type=True) == old


def test_an_unknown_field_named_xyt_of_another_message_is_left_as_it_is():
    """Only a clock's bin ``xyt`` (with its ``ids``) is unpacked: an event or command
    may carry any plain unknown field, and the log must keep it."""
    for body in ({"t": 1.0, "tick": 2, "xyt": 1}, {"t": 1.0, "tick": 2, "xyt": [1.0]},
                 {"t": 1.0, "tick": 2, "ids": ["a"], "xyt": "text"}):
        assert decode(encode(body)) == {"_v": SCHEMA_VERSION, **body}


def test_a_packed_clock_whose_poses_do_not_unpack_is_a_codec_error():
    bad = encode({"tick": 1, "t": 0.0, "ids": ["leader", "f1"], "xyt": b"\x00" * 24})
    with pytest.raises(CodecError, match="a clock whose poses do not unpack"):
        decode(bad)


@given(st.binary(max_size=64))
def test_garbage_is_a_codec_error_or_a_versioned_map(data):
    try:
        m = decode(data)
    except CodecError:
        return
    assert isinstance(m, dict) and m["_v"] == SCHEMA_VERSION


def test_other_schema_versions_are_refused():
    with pytest.raises(CodecError, match="schema 99"):
        decode(msgpack.packb({"_v": 99, "t": 0.0}))
    with pytest.raises(CodecError):
        decode(msgpack.packb([1, 2, 3]))
    assert decode(encode({"t": 1.5}))["t"] == 1.5


_plain_values = st.recursive(
    st.none() | st.booleans() | st.integers(-2**63, 2**64 - 1) | floats | st.text(max_size=8)
    | st.binary(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner,
                                                                   max_size=4),
    max_leaves=12)


@given(st.dictionaries(st.text(max_size=6), _plain_values, max_size=6))
def test_encode_gives_the_bytes_packb_gives_even_after_a_failed_encode(payload):
    """The kept per-thread packer starts every message afresh: what it gives is
    ``msgpack.packb``'s, also right after a payload it could not pack."""
    with pytest.raises(TypeError):
        encode({"tick": 1, "half": [1.0, object()]})  # packs "_v", "tick", then fails
    assert encode(payload) == msgpack.packb({"_v": SCHEMA_VERSION, **payload},
                                            use_bin_type=True)
