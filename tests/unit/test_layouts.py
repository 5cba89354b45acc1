"""The fast paths of the decoders (swarm.bus.layouts): every payload gets what the full
decoder gives it, the same values bit for bit or the same refusal, whatever the bytes;
and the fast path is the one taken for what this version's encoders put."""

from __future__ import annotations

import dataclasses
import math
import struct
from collections.abc import Mapping
from typing import Any

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.bus import messages as m
from swarm.bus.codec import cmd_msg, poses_msg
from swarm.bus.layouts import command_fields
from swarm.bus.messages import MAX_TICK, Rejected

ids = st.from_regex(r"[A-Za-z0-9_]{1,12}", fullmatch=True) | st.sampled_from(
    ["f1", "leader", "", "a/b", "f 1", "x" * 65])
any_floats = st.floats() | st.sampled_from([0.0, -0.0, math.inf, -math.inf, math.nan])
#: ticks around every width msgpack has for an integer, and past MAX_TICK
ticks = st.sampled_from([0, 1, 127, 128, 255, 256, 65535, 65536, 2**32 - 1, 2**32,
                         MAX_TICK, MAX_TICK + 1, 2**64 - 1, -1, -2, -33]) | st.integers(0, 70000)
bounds = st.sampled_from([math.inf, 0.0, 0.5, 6.0, 20.0, math.nan]) | st.floats(0, 100)
windows = st.none() | st.tuples(st.integers(0, 70000), st.integers(0, 70000)) | \
    st.just((0, MAX_TICK))


def _bits(value: Any) -> Any:
    """A decoded value with every float as its bits (-0.0 and 0.0 differ)."""
    if isinstance(value, float):
        return struct.pack(">d", value)
    if isinstance(value, Mapping):
        return (type(value).__name__, [(k, _bits(v)) for k, v in value.items()])
    if isinstance(value, tuple):
        return tuple(_bits(v) for v in value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return (type(value).__name__,
                tuple(_bits(getattr(value, f.name)) for f in dataclasses.fields(value)))
    return value


def outcome(decode: Any, *args: Any) -> tuple[str, Any]:
    try:
        return "taken", _bits(decode(*args))
    except Rejected as exc:
        return "refused", str(exc)


def same_as_full(data: bytes, robot: str, v_bound: float, w_bound: float,
                 window: tuple[int, int] | None) -> None:
    args = (data, robot, v_bound, w_bound, window)
    assert outcome(m.decode_cmd, *args) == outcome(m.decode_cmd_fully, *args)


def packed_int(value: int, width: int) -> bytes:
    """``value`` as msgpack packs an unsigned int of ``width`` bytes (0: fixint)."""
    if width == 0:
        return bytes([value])
    marker = {1: 0xcc, 2: 0xcd, 4: 0xce, 8: 0xcf}[width]
    return bytes([marker]) + value.to_bytes(width, "big")


@st.composite
def commands(draw: st.DrawFn) -> bytes:
    """A command as a controller packs it (any values, the bad ones too), with or
    without ``rx``, and now and then another field or the fields in another order."""
    info: dict[str, Any] = {"obs_tick": draw(ticks)}
    if draw(st.booleans()):
        info["rx"] = {"dropped": draw(st.booleans()), "delay": draw(any_floats)}
    if draw(st.integers(0, 9)) == 0:
        info["law_fault"] = {"law": "apf", "reason": draw(st.text(max_size=5))}
    tick = draw(ticks)
    try:
        data = cmd_msg(tick, draw(any_floats), draw(any_floats), draw(any_floats), info)
    except OverflowError:  # beyond what msgpack packs: bytes nobody can send
        data = b""
    if draw(st.integers(0, 9)) == 0:
        fields = msgpack.unpackb(data, strict_map_key=False) if data else {"_v": 1}
        keys = draw(st.permutations(list(fields)))
        data = msgpack.packb({k: fields[k] for k in keys})
    return data


@st.composite
def mutated(draw: st.DrawFn) -> bytes:
    """A controller's command with one byte changed, cut short or grown."""
    data = bytearray(draw(commands()))
    how = draw(st.sampled_from(["flip", "cut", "grow"]))
    if how == "flip" and data:
        at = draw(st.integers(0, len(data) - 1))
        data[at] = draw(st.integers(0, 255))
    elif how == "cut":
        data = data[:draw(st.integers(0, len(data)))]
    else:
        data += draw(st.binary(min_size=1, max_size=9))
    return bytes(data)


@settings(max_examples=2000)
@given(commands() | mutated() | st.binary(max_size=90), ids, bounds, bounds, windows)
def test_a_command_decodes_as_the_full_decoder_decodes_it(data: bytes, robot: str,
                                                          v_bound: float, w_bound: float,
                                                          window: tuple[int, int] | None
                                                          ) -> None:
    same_as_full(data, robot, v_bound, w_bound, window)


@settings(max_examples=500)
@given(st.sampled_from([0, 1, 2, 4, 8]), st.sampled_from([0, 1, 2, 4, 8]),
       st.integers(0, 127), st.integers(0, 127), any_floats, any_floats, any_floats,
       st.none() | st.tuples(st.sampled_from([0xc2, 0xc3]), any_floats), windows, bounds)
def test_every_width_of_a_tick_decodes_as_the_full_decoder_decodes_it(
        tick_width: int, obs_width: int, tick: int, obs: int, t: float, v: float,
        omega: float, rx: tuple[int, float] | None, window: tuple[int, int] | None,
        bound: float) -> None:
    """Ticks packed wider than msgpack's packer would (the same numbers to a decoder)."""
    def num(x: float) -> bytes:
        return b"\xcb" + struct.pack(">d", x)
    data = (bytes([0x86 if rx is None else 0x87]) + b"\xa2_v\x01\xa4tick"
            + packed_int(tick, tick_width) + b"\xa1t" + num(t) + b"\xa5v_lin" + num(v)
            + b"\xa5omega" + num(omega) + b"\xa8obs_tick" + packed_int(obs, obs_width))
    if rx is not None:
        data += b"\xa2rx\x82\xa7dropped" + bytes([rx[0]]) + b"\xa5delay" + num(rx[1])
    assert command_fields(data) is not None
    same_as_full(data, "f1", bound, bound, window)


def test_a_header_that_miscounts_the_fields_is_no_command_of_the_layout() -> None:
    six = cmd_msg(300, 15.0, 0.1, 0.2, {"obs_tick": 300})
    seven = cmd_msg(300, 15.0, 0.1, 0.2, {"obs_tick": 300, "rx": {"dropped": False,
                                                                  "delay": 0.05}})
    assert command_fields(six) is not None and command_fields(seven) is not None
    for data in (b"\x87" + six[1:], b"\x86" + seven[1:]):
        assert command_fields(data) is None
        same_as_full(data, "f1", 1.0, 1.0, None)


@settings(max_examples=300)
@given(st.integers(0, MAX_TICK), st.floats(0, 1e6), st.floats(-0.6, 0.6),
       st.floats(-2.0, 2.0), st.data())
def test_a_controllers_command_takes_the_fast_path(tick: int, t: float, v: float,
                                                   omega: float, data: st.DataObject) -> None:
    """What a controller puts is read without the general decoder (which would fail)."""
    info: dict[str, Any] = {"obs_tick": data.draw(st.integers(0, tick))}
    if data.draw(st.booleans()):
        info["rx"] = {"dropped": data.draw(st.booleans()), "delay": data.draw(
            st.floats(0, 10))}
    payload = cmd_msg(tick, t, v, omega, info)
    full = m.decode_cmd_fully(payload, "f1", 0.6, 2.0, (0, tick))  # the id known valid now

    def general(*_args: object) -> None:
        raise AssertionError("the general decoder was used")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(m, "decode_cmd_fully", general)
        fast = m.decode_cmd(payload, "f1", 0.6, 2.0, (0, tick))
    assert _bits(fast) == _bits(full)
    assert type(fast) is m.CmdMsg and fast == full and hash(fast) == hash(full)
    assert repr(fast) == repr(full)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.tick = 0  # type: ignore[misc]  # it is frozen: that is the point


@pytest.mark.parametrize("field", ["t", "v", "omega", "delay"])
@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan, -1.0])
def test_a_number_out_of_range_is_refused_as_the_full_decoder_refuses_it(
        field: str, value: float) -> None:
    """Each number of the layout, not finite (or negative where it may not be), with
    no bound that would refuse it anyway."""
    numbers = {"t": 15.0, "v": 0.1, "omega": 0.2, "delay": 0.05, field: value}
    data = cmd_msg(300, numbers["t"], numbers["v"], numbers["omega"],
                   {"obs_tick": 300, "rx": {"dropped": False, "delay": numbers["delay"]}})
    assert command_fields(data) is not None
    args = (data, "f1", math.inf, math.inf, None)
    if value != -1.0 or field in ("t", "delay"):
        assert outcome(m.decode_cmd_fully, *args)[0] == "refused"
    same_as_full(*args)


def decode_poses_fully(data: bytes, window: tuple[int, int] | None) -> m.PosesMsg:
    """decode_poses by the general path only (its entries checked field by field)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(m, "_plain_entries", lambda *_args: None)
        return m.decode_poses(data, window)


pose_values = st.floats(-1e300, 1e300) | any_floats | st.integers(-3, 3)
#: notes of an entry that world does not put for a robot driven over a perfect link
odd_notes = st.sampled_from([{}, {"parked": True}, {"stale": True, "cmd_tick": 3},
                             {"cmd_rx": {"dropped": True, "delay": 0.1}, "cmd_tick": 2},
                             {"tick": 2}, {"cmd_tick": True}, {"cmd_tick": 1.0},
                             {"cmd_tick": 2, "t": 1.0}, {"cmd_tick": 2, "stale": 1},
                             {"cmd_tick": 2, "extra": math.nan}, {"extra": [1, 2]}])
pose_ids = st.sampled_from(["leader", "f1", "f2", "f3"]) | ids


@st.composite
def poses_payloads(draw: st.DrawFn) -> bytes:
    """World's ``poses`` of a few robots (any positions and notes, the bad ones too;
    most notes a perfect link's), now and then with a byte changed or cut short."""
    tick = draw(ticks.filter(lambda k: 0 <= k < 2**64))
    poses, notes = {}, {}
    for robot in draw(st.lists(pose_ids, max_size=6, unique=True)):
        poses[robot] = draw(st.tuples(pose_values, pose_values, pose_values)
                            | st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3),
                                        st.floats(-4, 4)))
        if draw(st.integers(0, 3)):
            # (up to the largest integer msgpack holds: tick + 1 may be 2**64)
            notes[robot] = {"cmd_tick": draw(st.integers(-2, min(tick + 1, 2**64 - 1)))}
        elif draw(st.booleans()):
            notes[robot] = draw(odd_notes)
    data = poses_msg(tick, draw(any_floats), poses, notes)
    if draw(st.integers(0, 4)) == 0 and data:
        cut = bytearray(data)
        at = draw(st.integers(0, len(cut) - 1))
        cut[at] = draw(st.integers(0, 255))
        data = bytes(cut[:draw(st.integers(at, len(cut)))])
    return data


@settings(max_examples=1500)
@given(poses_payloads() | st.binary(max_size=90), windows)
def test_poses_decode_as_the_full_decoder_decodes_them(data: bytes,
                                                       window: tuple[int, int] | None
                                                       ) -> None:
    for robot in ("leader", "f1", "f2"):
        m.decode_cmd_fully(cmd_msg(0, 0.0, 0.0, 0.0), robot, 1.0, 1.0)  # known ids
    assert outcome(m.decode_poses, data, window) == outcome(decode_poses_fully, data, window)


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan, 1e308])
def test_a_position_not_finite_is_refused_as_the_full_decoder_refuses_it(value: float
                                                                         ) -> None:
    """The sum of the positions overflows, or one is not finite: the full decoder
    decides (1e308 twice sums to inf and is taken)."""
    poses = {"leader": (1e308, 0.0, 0.0), "f1": (value, 0.0, 0.0), "f2": (0.0, 0.0, 0.0)}
    data = poses_msg(5, 0.25, poses, {r: {"cmd_tick": 4} for r in poses})
    m.decode_poses(poses_msg(5, 0.25, {}, {}))
    assert outcome(m.decode_poses, data, None) == outcome(decode_poses_fully, data, None)
    assert outcome(m.decode_poses, data, None)[0] == ("taken" if value == 1e308
                                                      else "refused")


def test_worlds_poses_take_the_fast_path() -> None:
    """World's ``poses`` of robots driven over perfect links is read without checking
    each entry field by field (which would fail here)."""
    poses = {r: (1.5, -2.0, 0.25) for r in ("leader", "f1", "f2")}
    data = poses_msg(300, 15.0, poses, {r: {"cmd_tick": 299} for r in poses})
    expected = _bits(decode_poses_fully(data, None))

    def general(*_args: object) -> None:
        raise AssertionError("the entries were checked one by one")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(m, "_entries", general)
        fast = m.decode_poses(data)
    assert _bits(fast) == expected
    full = decode_poses_fully(data, None)
    for robot, pose in fast.robots.items():
        assert type(pose) is m.PoseMsg and pose == full.robots[robot]
        assert hash(pose) == hash(full.robots[robot]) and repr(pose) == repr(full.robots[robot])
        with pytest.raises(dataclasses.FrozenInstanceError):
            pose.x = 0.0  # type: ignore[misc]  # it is frozen: that is the point


@pytest.mark.parametrize("entry", [[1.0, 2.0, 3.0, 4], "abcd", b"abcd", 4, None,
                                   {"x": 1.0, "y": 2.0, "theta": 3.0, "cmd_tick": 1,
                                    "stale": False}])
def test_an_entry_not_of_worlds_layout_is_judged_by_the_full_decoder(entry: Any) -> None:
    good = {"x": 1.0, "y": 2.0, "theta": 0.5, "cmd_tick": 2}
    data = msgpack.packb({"_v": 1, "tick": 3, "t": 0.15,
                          "robots": {"leader": good, "f1": entry, "f2": good}},
                         use_bin_type=True)
    m.decode_poses(msgpack.packb({"_v": 1, "tick": 3, "t": 0.15, "robots": {"f1": good,
                                  "f2": good, "leader": good}}))  # known ids
    assert outcome(m.decode_poses, data, None) == outcome(decode_poses_fully, data, None)
