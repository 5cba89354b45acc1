"""The fast paths of the decoders (swarm.bus.layouts): every payload gets what the full
decoder gives it, the same values bit for bit or the same refusal, whatever the bytes;
and the fast path is the one taken for what this version's encoders put."""

from __future__ import annotations

import dataclasses
import math
import struct
from typing import Any

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.bus import messages as m
from swarm.bus.codec import cmd_msg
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
    m.decode_cmd_fully(payload, "f1", 0.6, 2.0)  # the id is known valid now
    expected = _bits(m.decode_cmd_fully(payload, "f1", 0.6, 2.0, (0, tick)))

    def general(*_args: object) -> None:
        raise AssertionError("the general decoder was used")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(m, "decode_cmd_fully", general)
        assert _bits(m.decode_cmd(payload, "f1", 0.6, 2.0, (0, tick))) == expected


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
