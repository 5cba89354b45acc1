"""The exact bytes this version's encoders give, read without a general msgpack decode.

World takes in one ``cmd/<robot>`` a robot a tick and the recorder checks each again
(world relays them): at 1,000 robots the full decoder (:func:`swarm.bus.messages.
decode_cmd`: msgpack into a map, then a check a field) was the largest share of
both processes' CPU. A command as :func:`swarm.bus.codec.cmd_msg` packs it has one
layout: a map of ``_v``, ``tick``, ``t``, ``v_lin``, ``omega``, ``obs_tick`` and
(when its link did something) ``rx``, in that order, each number a float64 but the
ticks. One precompiled pattern matches those bytes (the constant ones exactly, each
tick as msgpack may pack a non-negative integer) and one ``struct`` call reads the
numbers. This module only reads: :func:`command_fields` says what such bytes hold,
or None for any other bytes; the decoder checks the values (finite, in range) and
hands every payload that is not of this layout, or whose values it would refuse,
to the full decoder, so what is taken and what is refused, and why, never depends
on this path (``tests/unit/test_layouts.py`` holds the two together).
"""

from __future__ import annotations

import re
import struct

#: A non-negative msgpack integer, in any width msgpack has for one: positive fixint,
#: uint 8, 16, 32, 64 (the packer takes the narrowest; a wider one means the same).
_UINT = rb"([\x00-\x7f]|\xcc.|\xcd..|\xce.{4}|\xcf.{8})"
#: ``cmd/<robot>`` as ``cmd_msg(tick, t, v, omega, {"obs_tick": k[, "rx": {...}]})``
#: packs it: group 1 the tick, 2 ``obs_tick``, 3 ``rx`` (if there).
_COMMAND = re.compile(
    rb"[\x86\x87]\xa2_v\x01\xa4tick" + _UINT
    + rb"\xa1t\xcb.{8}\xa5v_lin\xcb.{8}\xa5omega\xcb.{8}\xa8obs_tick" + _UINT
    + rb"(\xa2rx\x82\xa7dropped[\xc2\xc3]\xa5delay\xcb.{8})?", re.DOTALL)
#: ``t``, ``v_lin``, ``omega`` (big-endian float64, as msgpack packs them), from 3 bytes
#: after the tick: ``\xa1t\xcb`` before the first, a key and ``\xcb`` between.
_NUMBERS = struct.Struct(">d7xd7xd")
#: ``rx``'s ``dropped`` (``\xc3``: true) and ``delay``, from its key's first byte.
_RX = struct.Struct(">12xB7xd")
_TRUE = 0xc3

#: What :func:`command_fields` reads: tick, t, v_lin, omega, obs_tick, and ``rx``'s
#: (dropped, delay) or None.
CommandFields = tuple[int, float, float, float, int, "tuple[bool, float] | None"]


def command_fields(data: bytes) -> CommandFields | None:
    """The fields of a command laid out as :func:`swarm.bus.codec.cmd_msg` lays out
    a controller's (see the module docstring), unchecked; None for any other bytes."""
    m = _COMMAND.fullmatch(data)
    if m is None:
        return None
    raw_tick, raw_obs, raw_rx = m.groups()
    rx: tuple[bool, float] | None = None
    if raw_rx is None:
        if data[0] != 0x86:  # seven entries said, six there
            return None
    elif data[0] != 0x87:
        return None
    else:
        dropped, delay = _RX.unpack_from(data, m.start(3))
        rx = (dropped == _TRUE, delay)
    t, v, omega = _NUMBERS.unpack_from(data, m.end(1) + 3)
    return (int.from_bytes(raw_tick[1:] or raw_tick, "big"), t, v, omega,
            int.from_bytes(raw_obs[1:] or raw_obs, "big"), rx)
