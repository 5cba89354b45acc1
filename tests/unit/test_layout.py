"""The log's per-tick records (swarm/logs/layout.py): the recorder's clock and ``notes``
from world's ``poses`` are the in-process run's, byte for byte (it takes no clock from
the bus)."""

from __future__ import annotations

import math
import struct

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st
from mcap.reader import make_reader

from swarm.bus.codec import clock_msg, cmd_msg, cmds_msg, poses_msg
from swarm.bus.messages import decode_cmds, decode_poses
from swarm.logs.layout import bus_payload, log_record, notes_msg, notes_of_poses
from swarm.logs.writer import Recording, RunLogWriter
from swarm.nodes.recorder import Recorder, clock_of_poses
from tests.conftest import CONFIGS
from tests.unit.test_recorder_end import FakeNode

ROBOTS = ["leader", "f1", "f2", "late"]
coordinate = st.floats(-1e3, 1e3, allow_nan=False)  # -0.0 and subnormals among them


@st.composite
def tick_of(draw):
    """A tick, every robot's pose of it, and the notes world had (a ``cmd_tick`` up to
    the tick, as the decoder wants)."""
    tick = draw(st.integers(0, 10**6))
    note = st.fixed_dictionaries({}, optional={
        "cmd_tick": st.integers(-1, tick),
        "cmd_rx": st.fixed_dictionaries({"dropped": st.booleans(),
                                         "delay": st.floats(0, 10, allow_nan=False)}),
        "stale": st.just(True), "parked": st.just(True)})
    poses = draw(st.dictionaries(st.sampled_from(ROBOTS), st.tuples(
        coordinate, coordinate, st.floats(-math.pi, math.pi)), min_size=1))
    return tick, poses, draw(st.dictionaries(st.sampled_from(ROBOTS), note))


@given(tick_of())
def test_the_recorders_notes_of_worlds_poses_are_the_in_process_records(case):
    tick, poses, notes = case
    t = tick * 0.05
    world = decode_poses(poses_msg(tick, t, poses, notes))
    in_process = notes_msg(tick, t, {r: n for r in poses if (n := notes.get(r))})
    assert notes_of_poses(world) == in_process
    assert clock_of_poses(world) == clock_msg(tick, t, poses)  # world's clock, its bytes


def test_the_clock_of_poses_is_worlds_clock_to_the_bit_and_in_its_order():
    poses = {"f1": (-1.0, -0.0, 3.0), "leader": (1.0, 2.0, 5e-324)}  # -0, a subnormal
    clock = clock_msg(3, 0.15, poses)
    assert clock_of_poses(decode_poses(poses_msg(3, 0.15, poses, {}))) == clock
    (bits,) = struct.unpack("<q", struct.pack("<d", 2.0))
    (next_up,) = struct.unpack("<d", struct.pack("<q", bits + 1))
    for other in ({"f1": (-1.0, -0.0, 3.0), "leader": (1.0, next_up, 5e-324)},  # one ulp
                  {"leader": (1.0, 2.0, 5e-324), "f1": (-1.0, -0.0, 3.0)},  # the order
                  {"f1": (-1.0, 0.0, 3.0), "leader": (1.0, 2.0, 5e-324)}):  # +0
        assert clock_of_poses(decode_poses(poses_msg(3, 0.15, other, {}))) != clock


def test_the_recorder_logs_the_clock_and_notes_of_worlds_poses(tmp_path):
    """World's clock goes to the controllers alone: the recorder writes each tick's clock
    from world's ``poses`` (the same robots, order and positions), then its notes."""
    node, path = FakeNode(), tmp_path / "run.mcap"
    writer = RunLogWriter(path)
    recorder = Recorder(node, Recording(writer, (CONFIGS / "exp7.toml").read_text()))
    poses = {"leader": (1.0, 2.0, 0.5), "f1": (-1.0, 0.25, 3.0)}
    note = {"leader": {"cmd_tick": 4}, "f1": {"cmd_tick": 4, "stale": True}}
    for tick in (5, 6):
        data = poses_msg(tick, tick * 0.05, poses, note)
        recorder.on_poses("swarm/r/poses", data, decode_poses(data))
    relay = cmds_msg(6, 0.3, [(r, cmd_msg(5, 0.25, 0.1, 0.0)) for r in poses])
    recorder.on_cmds("swarm/r/cmds", relay, decode_cmds(relay))
    recorder.flush()
    writer.finish()
    assert node.rejected == []
    with open(path, "rb") as fh:
        logged = [(ch.topic, m.data) for _s, ch, m in make_reader(fh).iter_messages()
                  if ch.topic.startswith("swarm/")]
    assert [topic for topic, _ in logged] == ["swarm/r/clock", "swarm/r/notes",
                                              "swarm/r/cmds", "swarm/r/clock",
                                              "swarm/r/notes"]  # by time
    assert logged[1][1] == notes_msg(5, 0.25, note)
    relayed = cmds_msg(5, 0.25, [(r, cmd_msg(5, 0.25, 0.1, 0.0)) for r in poses])
    assert logged[2][1] == log_record("cmds", relayed) != relayed  # as planes (layout 3)
    assert bus_payload("cmds", logged[2][1]) == relayed
    assert [bus_payload("clock", data) for _, data in logged[::3]] == [clock_msg(k, k * 0.05, poses)
                                                              for k in (5, 6)]



def test_a_relay_riding_in_poses_is_logged_as_one_world_put_on_cmds(tmp_path):
    """World puts its relay in the tick's ``poses`` when it fits there: the log is the
    same, byte for byte, as when it put the same commands on ``cmds`` after it."""
    poses = {"leader": (1.0, 2.0, 0.5), "f1": (-1.0, 0.25, 3.0)}
    relays = {tick: [(r, cmd_msg(tick - 1, (tick - 1) * 0.05, 0.1 * tick, 0.0)) for r in poses]
              for tick in (5, 6, 7)}

    def log_of(riding: bool) -> list[tuple[str, bytes]]:
        node, path = FakeNode(), tmp_path / f"{riding}.mcap"
        writer = RunLogWriter(path)
        recorder = Recorder(node, Recording(writer, (CONFIGS / "exp7.toml").read_text()))
        for tick, relay in relays.items():
            data = poses_msg(tick, tick * 0.05, poses, {}, relay if riding else ())
            recorder.on_poses("swarm/r/poses", data, decode_poses(data))
            if not riding:
                sent = cmds_msg(tick, tick * 0.05, relay)
                recorder.on_cmds("swarm/r/cmds", sent, decode_cmds(sent))
        recorder.flush()
        writer.finish()
        assert node.rejected == []
        with open(path, "rb") as fh:
            return [(ch.topic, m.data) for _s, ch, m in make_reader(fh).iter_messages()]

    riding = log_of(True)
    assert riding == log_of(False)
    assert sum(topic == "swarm/r/cmds" for topic, _ in riding) == 3  # ticks 4, 5, 6


# -- layout 3: the clock's and the commands' bytes as planes -----------------------
def plain_rows(planes: bytes, width: int) -> bytes:
    """Byte planes back to rows, as docs/protocol.md says (no numpy)."""
    n = len(planes) // width
    return bytes(planes[k * n + i] for i in range(n) for k in range(width))


@given(tick_of(), st.floats(0, 1e6, allow_nan=False))
def test_a_clock_is_logged_as_planes_and_read_back_byte_for_byte(case, t):
    tick, poses, _notes = case
    clock = clock_msg(tick, t, poses)
    record = log_record("clock", clock)
    assert record != clock and bus_payload("clock", record) == clock
    logged = msgpack.unpackb(record)
    assert list(logged) == ["_v", "tick", "t", "ids", "xyt_planes"]
    assert plain_rows(logged["xyt_planes"], 24) == msgpack.unpackb(clock)["xyt"]


command = st.builds(cmd_msg, st.integers(0, 10**9), st.floats(0, 1e6, allow_nan=False),
                    st.floats(-2, 2), st.floats(-5, 5),
                    st.fixed_dictionaries({}, optional={
                        "obs_tick": st.integers(-1, 10**9),
                        "rx": st.fixed_dictionaries({"dropped": st.booleans()})}))


@given(st.lists(st.tuples(st.sampled_from(ROBOTS + [f"f{i}" for i in range(9)]), command),
                min_size=1, max_size=40), st.booleans())
def test_commands_of_every_size_are_logged_as_planes_and_read_back_byte_for_byte(cmds, last):
    relay = cmds_msg(7, 0.35, cmds, last=last)
    record = log_record("cmds", relay)
    assert record != relay and bus_payload("cmds", record) == relay
    assert list(msgpack.unpackb(record)) == ["_v", "tick", "t", "ids", "sizes", "cmd_planes",
                                             *(["last"] if last else [])]


LEAVES = st.sampled_from(["clock", "cmds", "notes", "event/done"])
#: Maps shaped like the records of planes, of either leaf, and like the wrapper.
RECORD_SHAPED = st.one_of(
    st.builds(lambda planes: {"_v": 1, "tick": 1, "t": 0.05, "ids": ["f1", "f2"],
                              "xyt_planes": planes}, st.binary(max_size=60)),
    st.builds(lambda planes, sizes, last: {
        "_v": 1, "tick": 1, "t": 0.05, "ids": [f"f{i}" for i in range(len(sizes))],
        "sizes": sizes, "cmd_planes": planes, **({"last": True} if last else {})},
        st.binary(max_size=60), st.lists(st.integers(-2, 40), max_size=4), st.booleans()),
    st.builds(lambda inner: {"as_it_came": inner}, st.binary(max_size=60)))


@given(LEAVES, st.one_of(st.binary(max_size=300), RECORD_SHAPED.map(msgpack.packb)))
def test_any_payload_is_logged_so_that_it_reads_back_as_it_came(leaf, data):
    assert bus_payload(leaf, log_record(leaf, data)) == data


@pytest.mark.parametrize(("leaf", "shape"), [
    ("clock", {"_v": 1, "tick": 1, "t": 0.05, "ids": ["f1"], "sizes": [2],
               "cmd_planes": b"ab"}),  # a cmds record's shape on the clock's channel
    ("cmds", {"_v": 1, "tick": 1, "t": 0.05, "ids": ["f1"], "xyt_planes": bytes(24)}),
    ("clock", {"_v": 1, "tick": 1, "t": 0.05, "ids": ["f1"], "xyt_planes": bytes(24)}),
    ("cmds", {"_v": 1, "tick": 1, "t": 0.05, "ids": ["f1"], "sizes": [2],
              "cmd_planes": b"ab"}),
    ("cmds", {"as_it_came": b"x"})])
def test_a_payload_shaped_like_a_record_reads_back_as_it_came(leaf, shape):
    """No bus decoder takes these, but the log still gives them back as they came: a
    shape of the other leaf is left as it is, one of the leaf's own is wrapped."""
    data = msgpack.packb(shape)
    assert bus_payload(leaf, log_record(leaf, data)) == data


@given(RECORD_SHAPED.map(msgpack.packb), LEAVES)
def test_a_broken_record_of_planes_reads_as_it_is_and_never_raises(record, leaf):
    out = bus_payload(leaf, record)  # planes of a length that fits are rows of that length
    if msgpack.unpackb(record) == {"as_it_came": out}:
        return  # the wrapper of a payload as it came
    assert out == record or {"xyt", "cmds"} & set(msgpack.unpackb(out))


def test_a_record_of_many_sizes_is_refused_at_once():
    """Sizes that do not add up to the planes: the record is given back as it is (the
    sums are compared before any size is unpacked)."""
    sizes = list(range(1, 8_001))
    record = msgpack.packb({"_v": 1, "tick": 1, "t": 0.05, "ids": ["f"] * len(sizes),
                            "sizes": sizes, "cmd_planes": b"ab"})
    assert bus_payload("cmds", record) == record


def test_a_payload_that_would_not_come_back_as_it_came_is_logged_as_it_came():
    clock = clock_msg(3, 0.15, {"leader": (1.0, 2.0, 0.5)})
    single = clock.replace(b"\xcb" + struct.pack(">d", 0.15), b"\xca" + struct.pack(">f", 0.15))
    assert single != clock and log_record("clock", single) == single  # t as float32
    other_order = msgpack.packb({"_v": 1, "t": 0.15, "tick": 3, **{
        k: v for k, v in msgpack.unpackb(clock).items() if k in ("ids", "xyt")}})
    assert log_record("clock", other_order) == other_order
