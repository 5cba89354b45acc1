"""swarm.bus.messages: what the encoders write decodes to the same values, and every
kind of bad payload is refused with a one-line reason naming key kind and field."""

from __future__ import annotations

import contextlib
import math
import pickle
import struct
import tomllib

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.bus import codec
from swarm.bus import messages as m
from swarm.bus.codec import clock_msg, cmd_msg, encode, end_msg, pose_msg
from swarm.bus.messages import (
    MAX_DEPTH,
    MAX_PAYLOAD_BYTES,
    MAX_ROBOTS,
    MAX_TICK,
    RejectCounter,
    Rejected,
    decode_clock,
    decode_cmd,
    decode_cmds,
    decode_done,
    decode_end,
    decode_event,
    decode_notes,
    decode_path,
    decode_plan_reply,
    decode_pose,
    decode_poses,
    decode_snapshot,
    decode_spawn_reply,
    decode_spawn_request,
    decode_state_part,
    join_state,
)
from swarm.logs.layout import notes_of_poses

ids = st.from_regex(r"[A-Za-z0-9_]{1,64}", fullmatch=True)
floats = st.floats(allow_nan=False, allow_infinity=False)
times = st.floats(min_value=0.0, allow_nan=False, allow_infinity=False)
ticks = st.integers(0, MAX_TICK)
nums = floats | st.integers(-(2**53), 2**53)  # msgpack may carry a number as an int
poses3 = st.tuples(floats, floats, floats)
rx = st.fixed_dictionaries({"dropped": st.booleans(), "delay": times})


def raw(**fields: object) -> bytes:
    """A payload exactly as given (``_v`` first unless given), without codec's help."""
    return msgpack.packb({"_v": 1, **fields}, use_bin_type=True)


def bits(values: tuple[float, ...]) -> bytes:
    return struct.pack(f"<{len(values)}d", *values)


def test_schema_version_is_the_codecs():
    assert m.SCHEMA_VERSION == codec.SCHEMA_VERSION


def test_a_snapshot_part_is_as_large_as_the_codec_cuts_them():
    assert m.MAX_STATE_PART_BYTES == codec.STATE_PART_BYTES


def state_world(data: bytes) -> object:
    return decode_state_part(data, "world")


# -- round trips ---------------------------------------------------------------
@given(ticks, times, st.dictionaries(ids, poses3, max_size=50))
def test_clock_roundtrip_is_bit_for_bit(tick, t, poses):
    msg = decode_clock(clock_msg(tick, t, poses))
    assert (msg.tick, msg.t) == (tick, t)
    assert list(msg.poses) == list(poses)
    assert all(bits(msg.poses[r]) == bits(p) for r, p in poses.items())


def test_a_clock_after_one_with_the_same_ids_decodes_the_same_and_checks_the_rest():
    a = {"leader": (0.0, 1.0, 0.0), "f1": (2.0, 3.0, 0.5)}
    first, again = decode_clock(clock_msg(1, 0.05, a)), decode_clock(clock_msg(2, 0.1, a))
    assert again.poses.as_dict() == first.poses.as_dict() == a
    swapped = decode_clock(clock_msg(3, 0.15, {"f1": a["f1"], "leader": a["leader"]}))
    assert list(swapped.poses) == ["f1", "leader"] and swapped.poses["f1"] == a["f1"]
    decode_clock(clock_msg(4, 0.2, a))
    with pytest.raises(Rejected, match=r"xyt\.f1\[0\]: not a finite number"):
        decode_clock(clock_msg(5, 0.25, {**a, "f1": (math.nan, 0.0, 0.0)}))
    twice = raw(tick=6, t=0.3, ids=["leader", "leader"], xyt=bits((0.0,) * 6))
    with pytest.raises(Rejected, match="listed twice"):
        decode_clock(twice)


@given(st.dictionaries(ids, st.tuples(nums, nums, nums), min_size=1, max_size=10))
def test_clock_takes_ints_as_floats(poses):
    msg = decode_clock(clock_msg(3, 0.15, poses))
    for r, p in poses.items():
        assert msg.poses[r] == tuple(float(v) for v in p)
        assert all(type(v) is float for v in msg.poses[r])


@st.composite
def pose_notes(draw: st.DrawFn, tick: int) -> dict[str, object]:
    return draw(st.fixed_dictionaries({}, optional={
        "cmd_tick": st.integers(-1, tick), "cmd_rx": rx, "stale": st.booleans(),
        "parked": st.booleans()}))


@given(ids, ticks.flatmap(lambda k: st.tuples(st.just(k), pose_notes(k))), times, poses3)
def test_pose_roundtrip(robot, tick_note, t, pose):
    tick, note = tick_note
    msg = decode_pose(pose_msg(tick, t, pose, note), robot)
    assert (msg.tick, msg.t) == (tick, t) and bits((msg.x, msg.y, msg.theta)) == bits(pose)
    assert msg.cmd_tick == note.get("cmd_tick")
    assert msg.cmd_rx == (m.LinkRx(**note["cmd_rx"]) if "cmd_rx" in note else None)
    assert (msg.stale, msg.parked) == (note.get("stale", False), note.get("parked", False))


@given(ticks.flatmap(lambda k: st.tuples(
           st.just(k), st.dictionaries(ids, st.tuples(poses3, pose_notes(k)), max_size=6))),
       times)
def test_poses_roundtrip_gives_each_robot_the_bytes_of_its_pose_message(tick_robots, t):
    """One ``poses`` message a tick: each entry, written back as ``pose/<robot>``, is the
    very message world sent per robot before (the log reads as it did)."""
    tick, robots = tick_robots
    data = codec.poses_msg(tick, t, {r: p for r, (p, _n) in robots.items()},
                           {r: n for r, (_p, n) in robots.items() if n})
    msg = m.decode_poses(data)
    assert (msg.tick, msg.t) == (tick, t) and list(msg.robots) == list(robots)
    for r, (pose, note) in robots.items():
        assert codec.pose_msg_of_body(tick, t, msg.bodies[r]) == pose_msg(tick, t, pose, note)
        one = decode_pose(pose_msg(tick, t, pose, note), r)
        assert msg.robots[r] == one


@pytest.mark.parametrize(("robots", "reason"), [
    ({"f1": {"x": 1.0, "y": 2.0}}, "poses: robots.f1.theta: missing"),
    ({"f1": {"x": 1.0, "y": math.nan, "theta": 0.0}}, "poses: robots.f1.y: not a finite"),
    ({"f1": [1.0, 2.0, 0.0]}, "poses: robots.f1: expected a map"),
    ({"f1": {"x": 1.0, "y": 2.0, "theta": 0.0, "cmd_tick": 6}}, "poses: robots.f1.cmd_tick"),
    ({"f 1": {"x": 1.0, "y": 2.0, "theta": 0.0}}, "poses: robots:"),
    ({"f1": {"x": 1.0, "y": 2.0, "theta": 0.0, "tick": "evil"}}, "poses: robots.f1.tick: not"),
    ({"f1": {"x": 1.0, "y": 2.0, "theta": 0.0, "t": -5.0}}, "poses: robots.f1.t: not"),
    ({"f1": {"x": 1.0, "y": 2.0, "theta": 0.0, "_v": 99}}, "poses: robots.f1._v: not"),
])
def test_a_bad_entry_refuses_the_whole_poses_message(robots, reason):
    data = msgpack.packb({"_v": 1, "tick": 5, "t": 0.25, "robots": robots})
    with pytest.raises(Rejected) as exc:
        m.decode_poses(data)
    assert str(exc.value).startswith(reason), str(exc.value)


@given(ticks, times, st.dictionaries(ids, poses3, max_size=6),
       st.lists(st.tuples(ids, st.binary(max_size=64)), max_size=20))
def test_poses_carries_worlds_relay_as_cmds_does(tick, t, poses, cmds):
    """The commands world relays in a tick's ``poses`` come back as a ``cmds`` message of
    them would give them: robot and bytes, in their order (none: no ``cmds`` field)."""
    data = codec.poses_msg(tick, t, poses, {}, cmds)
    assert m.decode_poses(data).cmds == m.decode_cmds(codec.cmds_msg(tick, t, cmds)).cmds
    assert (b"\xa4cmds" in data) == bool(cmds)
    assert m.decode_poses(data).robots == m.decode_poses(codec.poses_msg(tick, t, poses,
                                                                         {})).robots


@pytest.mark.parametrize(("cmds", "reason"), [
    ({"f1": b"x"}, "poses: cmds: expected an array of [robot, bin], got map"),
    ([["f1"]], "poses: cmds[0]: expected [robot, bin], got 1 element"),
    ([["f1", b"x"], ["f 1", b"x"]], "poses: cmds[1][0]: not a robot id: 'f 1'"),
    ([["f1", "x"]], "poses: cmds[0][1]: expected bin, got string"),
])
def test_a_bad_relayed_entry_refuses_the_whole_poses_message(cmds, reason):
    data = encode({"tick": 5, "t": 0.25, "robots": {"f1": {"x": 1.0, "y": 2.0, "theta": 0.0}},
                   "cmds": cmds})
    with pytest.raises(Rejected) as exc:
        m.decode_poses(data)
    assert str(exc.value).startswith(reason), str(exc.value)


@given(ticks.flatmap(lambda k: st.tuples(
           st.just(k), st.dictionaries(ids, st.tuples(poses3, pose_notes(k)), max_size=6))),
       times)
def test_a_notes_record_decodes_as_the_notes_of_its_poses(tick_robots, t):
    """The log's ``notes`` (layout 2) of a ``poses`` message: each robot's notes as the
    poses message's entry has them, its position left to the clock."""
    tick, robots = tick_robots
    poses = m.decode_poses(codec.poses_msg(tick, t, {r: p for r, (p, _n) in robots.items()},
                                           {r: n for r, (_p, n) in robots.items() if n}))
    notes = decode_notes(notes_of_poses(poses))
    assert (notes.tick, notes.t) == (tick, t)
    assert list(notes.notes) == [r for r, (_p, n) in robots.items() if n]
    for r, note in notes.notes.items():
        full = poses.robots[r]
        assert (note.cmd_tick, note.cmd_rx, note.stale, note.parked) == \
            (full.cmd_tick, full.cmd_rx, full.stale, full.parked)


@pytest.mark.parametrize(("notes", "reason"), [
    ({"f1": {"x": 1.0}}, "notes: notes.f1.x: not a field of a note"),
    ({"f1": {"tick": 3}}, "notes: notes.f1.tick: not a field of a note"),
    ({"f1": [1, 2]}, "notes: notes.f1: expected a map"),
    ({"f1": {"cmd_tick": 6}}, "notes: notes.f1.cmd_tick"),
    ({"f1": {"parked": "yes"}}, "notes: notes.f1.parked"),
    ({"f 1": {}}, "notes: notes:"),
    ([], "notes: notes: expected a map"),
])
def test_a_bad_note_refuses_the_whole_notes_record(notes, reason):
    data = msgpack.packb({"_v": 1, "tick": 5, "t": 0.25, "notes": notes})
    with pytest.raises(Rejected) as exc:
        decode_notes(data)
    assert str(exc.value).startswith(reason), str(exc.value)


@given(ids, ticks, times, st.floats(-0.6, 0.6), st.floats(-2.0, 2.0), st.data())
def test_cmd_roundtrip(robot, tick, t, v, w, data):
    info = data.draw(st.fixed_dictionaries({}, optional={"obs_tick": st.integers(-1, tick),
                                                         "rx": rx}))
    msg = decode_cmd(cmd_msg(tick, t, v, w, info), robot, 0.6, 2.0)
    assert (msg.tick, msg.t, msg.v_lin, msg.omega) == (tick, t, v, w)
    assert msg.obs_tick == info.get("obs_tick")
    assert msg.rx == (m.LinkRx(**info["rx"]) if "rx" in info else None)


@given(ticks, times, st.lists(st.tuples(ids, st.binary(max_size=64)), max_size=20),
       st.booleans())
def test_cmds_roundtrip_keeps_each_command_as_it_came(tick, t, cmds, last):
    """World's relay of the commands it took in: robot and bytes, in their order."""
    msg = m.decode_cmds(codec.cmds_msg(tick, t, cmds, last))
    assert (msg.tick, msg.t, msg.cmds, msg.last) == (tick, t, tuple(cmds), last)
    assert m.decode_for_key(["cmds"], codec.cmds_msg(tick, t, cmds, last)) == msg


@pytest.mark.parametrize(("cmds", "reason"), [
    ({"f1": b"x"}, "cmds: cmds: expected an array of [robot, bin], got map"),
    ([["f1"]], "cmds: cmds[0]: expected [robot, bin], got 1 element"),
    ([["f1", b"x", 3]], "cmds: cmds[0]: expected [robot, bin], got 3 elements"),
    ([["f1", b"x"], ["f 1", b"x"]], "cmds: cmds[1][0]: not a robot id: 'f 1'"),
    ([[7, b"x"]], "cmds: cmds[0][0]: expected a robot id, got int"),
    ([["f1", "x"]], "cmds: cmds[0][1]: expected bin, got string"),
])
def test_a_bad_entry_refuses_the_whole_cmds_message(cmds, reason):
    data = encode({"tick": 1, "t": 0.05, "cmds": cmds})
    with pytest.raises(Rejected) as exc:
        m.decode_cmds(data)
    assert str(exc.value).startswith(reason), str(exc.value)


def test_cmds_last_must_be_a_bool():
    with pytest.raises(Rejected, match="cmds: last: expected true or false"):
        m.decode_cmds(encode({"tick": 1, "t": 0.05, "cmds": [], "last": 1}))


def test_cmds_caps_how_many_commands_it_carries():
    data = encode({"tick": 1, "t": 0.05, "cmds": [["f1", b""]] * (MAX_ROBOTS + 1)})
    with pytest.raises(Rejected, match="over the cap"):
        m.decode_cmds(data)


@given(ids, times, st.lists(st.tuples(floats, floats), min_size=1, max_size=30))
def test_path_and_plan_reply_roundtrip(robot, t, points):
    data = encode({"t": t, "robot": robot, "points": [list(p) for p in points]})
    for msg in (decode_path(data, robot), decode_plan_reply(data)):
        assert (msg.t, msg.robot, msg.points) == (t, robot, tuple(points))


plain = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**63), 2**64 - 1) | floats | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner,
                                                                 max_size=3),
    max_leaves=12)


def as_tuples(value: object) -> object:
    if isinstance(value, list):
        return tuple(as_tuples(v) for v in value)
    if isinstance(value, dict):
        return {k: as_tuples(v) for k, v in value.items()}
    return value


@given(ids.filter(lambda k: k != "done"), times, ticks,
       st.dictionaries(st.text(max_size=8).filter(lambda k: k not in ("_v", "t", "tick")),
                       plain, max_size=5))
def test_event_roundtrip_keeps_a_plain_body(kind, t, tick, body):
    msg = decode_event(encode({"t": t, "tick": tick, **body}), kind)
    assert (msg.kind, msg.t, msg.tick) == (kind, t, tick)
    assert msg.body == as_tuples(body)


@given(times, ticks)
def test_end_roundtrip(t, tick):
    """``lockstep/end``, what the controllers stop on: its tick and time, no body."""
    assert decode_end(end_msg(t, tick)) == m.Event("end", t, tick, {})
    assert m.decode_for_key(["lockstep", "end"], end_msg(t, tick)) == m.Event("end", t, tick, {})


def done_body(**changes: object) -> dict[str, object]:
    body: dict[str, object] = {
        "completed": True, "reason": "converged", "ticks": 976, "sim_time_s": 48.8,
        "poses": {"leader": [10.5, 6.5, 0.86], "f1": [9.8, 5.7, 0.84]},
        "slots": {"f1": [1.0, 0.0]}, "parked": [],
        "collisions": [{"tick": 5, "time_s": 0.25, "a": "f1", "b": "obstacle"}],
        "min_separation_m": math.inf, "min_obstacle_clearance_m": -0.01,
        "lockstep_wall_s": 1.5}
    body.update(changes)
    return body


def test_done_is_typed_fully():
    data = encode({"t": 48.8, "tick": 976, **done_body()})
    done = decode_done(data)
    assert done.completed and done.reason == "converged" and done.ticks == 976
    assert done.poses == {"leader": (10.5, 6.5, 0.86), "f1": (9.8, 5.7, 0.84)}
    assert done.slots == {"f1": (1.0, 0.0)} and done.parked == ()
    assert done.collisions == (m.Collision(5, 0.25, "f1", "obstacle"),)
    assert done.min_separation_m == math.inf and done.min_obstacle_clearance_m == -0.01
    assert done.lockstep_wall_s == 1.5
    assert decode_event(data, "done").body["min_separation_m"] == math.inf


def snapshot_payload(**changes: object) -> bytes:
    from swarm.config import config_toml, parse_config
    cfg = parse_config(tomllib.loads(
        '[leader]\nstart = [0, 0, 0]\ngoal = [5, 5, 0]\n'
        '[[followers]]\nstart = [-1, 0, 0]\nd = 1.0\nphi = 0.0\n'), "inline")
    fields: dict[str, object] = {
        "t": 1.5, "tick": 30, "run": "exp7-1234-ab12cd", "config": config_toml(cfg),
        "poses": {"leader": [0.1, 0.0, 0.0], "f1": [-0.9, 0.0, 0.0]},
        "slots": {"f1": [1.0, 0.0]}, "parked": ["f1"],
        "live": ["leader/leader", "recorder/recorder", "world/world"]}
    fields.update(changes)
    return encode(fields)


def test_snapshot_roundtrip():
    snap = decode_snapshot(snapshot_payload())
    assert (snap.t, snap.tick, snap.run) == (1.5, 30, "exp7-1234-ab12cd")
    assert "[leader]" in snap.config and snap.parked == ("f1",)
    assert snap.poses["f1"] == (-0.9, 0.0, 0.0) and snap.slots == {"f1": (1.0, 0.0)}
    assert snap.live == ("leader/leader", "recorder/recorder", "world/world")


@given(ids, poses3, st.floats(min_value=1e-9, allow_infinity=False), floats)
def test_spawn_request_roundtrip(robot, start, d, phi):
    req = decode_spawn_request(encode({"id": robot, "start": list(start), "d": d, "phi": phi}),
                               robot)
    assert (req.id, req.start, req.d, req.phi, req.session) == (robot, start, d, phi, "")


def test_a_spawn_request_is_for_the_robot_of_its_key_and_may_say_its_session():
    """World reads the robot from the key (``spawn/<id>``, which the ACL grants each
    identity for its own id): a payload naming another robot is refused."""
    body = {"id": "j2", "start": [1.0, 2.0, 0.0], "d": 1.0, "phi": 0.0}
    with pytest.raises(Rejected, match=r"^spawn: id: 'j2' asked on the key of 'j1'$"):
        decode_spawn_request(encode(body), "j1")
    zid = "0123456789abcdef0123456789abcdef"
    assert decode_spawn_request(encode({**body, "session": zid}), "j2").session == zid
    for bad in ("XYZ", "0" * 33, 7):
        with pytest.raises(Rejected, match=r"^spawn: session: not a zenoh id"):
            decode_spawn_request(encode({**body, "session": bad}), "j2")
    # and the handed-out mark its join made (a world far behind its queue tells an old
    # request from a newer join's by it)
    mark = "4242 1766650000.123\n"
    assert decode_spawn_request(encode({**body, "mark": mark}), "j2").mark == mark
    assert decode_spawn_request(encode(body), "j2").mark == ""
    for bad in (b"4242 1766650000.123", 7, None):
        with pytest.raises(Rejected, match=r"^spawn: mark: expected a str"):
            decode_spawn_request(encode({**body, "mark": bad}), "j2")
    with pytest.raises(Rejected, match=r"^spawn: mark: 65 characters, over the 64-char"):
        decode_spawn_request(encode({**body, "mark": "x" * 65}), "j2")


def test_spawn_replies():
    ok = decode_spawn_reply(encode({"ok": True, "rejoin": False, "tick": 41}))
    assert ok == m.SpawnReply(True, rejoin=False, tick=41)
    no = decode_spawn_reply(encode({"ok": False, "reason": "start (1, 2) is inside an obstacle"}))
    assert no == m.SpawnReply(False, reason="start (1, 2) is inside an obstacle")


CASES = [("exp1", "", {}), ("exp3", "scheduled join", {}),
         ("exp7", "", {"latency": 0.1, "jitter": 0.02, "dropout": 0.2, "seed": 3})]


@pytest.mark.parametrize(("config", "join", "faults"), CASES)
def test_every_message_of_an_in_process_run_decodes(config, join, faults):
    """What the project logs passes, with the configured speed bounds: the bus messages
    (the clock, the tick's commands) and the log's own ``notes``."""
    from swarm.config import parse_config, to_scenario, with_fault_overrides
    from swarm.runner.inprocess import run_in_process
    from tests.unit.streams import ROOT, SCHEDULED_JOIN

    path = ROOT / "configs" / f"{config}.toml"
    cfg = parse_config(tomllib.loads(path.read_text() + (SCHEDULED_JOIN if join else "")),
                       str(path))
    cfg = with_fault_overrides(cfg, **faults)
    sent: list[tuple[str, bytes]] = []
    run_in_process(to_scenario(cfg), cfg.sim.seed, keep_trajectory=False,
                   sink=lambda leaf, _t, data: sent.append((leaf, data)))
    seen: set[str] = set()
    parts: dict[tuple[str, int], list] = {}
    for leaf, data in sent:
        kind, _, rest = leaf.partition("/")
        seen.add(kind)
        plain_msg = codec.decode(data)
        if kind == "clock":
            msg = decode_clock(data, tick_window=(plain_msg["tick"], plain_msg["tick"]))
            assert msg.poses == {r: tuple(p) for r, p in plain_msg["poses"].items()}
            clock = msg
        elif kind == "notes":  # with its clock's positions, what world's poses message was
            poses = codec.poses_msg(plain_msg["tick"], plain_msg["t"], clock.poses,
                                    plain_msg["notes"])
            assert notes_of_poses(decode_poses(poses)) == data
            assert decode_notes(data).notes.keys() == plain_msg["notes"].keys()
        elif kind == "cmds":
            for robot, cmd in decode_cmds(data).cmds:
                lim = cfg.leader if robot == "leader" else cfg.apf
                assert decode_cmd(cmd, robot, lim.v_max, lim.omega_max).tick == plain_msg["tick"]
        elif kind == "path":
            assert len(decode_path(data, rest).points) == len(plain_msg["points"])
        elif kind == "state":
            parts.setdefault((rest, plain_msg["tick"]), []).append(decode_state_part(data, rest))
        else:
            assert decode_event(data, rest).tick == plain_msg["tick"]
            if rest == "done":
                done = decode_done(data)
                assert done.ticks == plain_msg["ticks"] and done.counts == plain_msg["counts"]
    assert seen == {"clock", "notes", "cmds", "path", "event", "state"}
    for (owner, tick), got in parts.items():  # every snapshot whole, of a plain map
        assert join_state(got).tick == tick and owner in ("world", *cfg.follower_ids,
                                                          "leader", "late")


# -- rejections ----------------------------------------------------------------
def cmd_f1(data: bytes) -> object:
    return decode_cmd(data, "f1", 0.6, 2.0)


def spawn_j1(data: bytes) -> object:
    return decode_spawn_request(data, "j1")


EXT = msgpack.packb({"_v": 1, "tick": msgpack.ExtType(5, b"x"), "t": 0.0, "poses": {}})
STAMP = msgpack.packb({"_v": 1, "tick": 1, "t": msgpack.Timestamp(1, 0), "poses": {}},
                      datetime=False)
POSES = {"ids": ["leader"], "xyt": bits((0.0, 0.0, 0.0))}  # a clock's packed poses
NO_POSES = {"ids": [], "xyt": b""}

REJECTIONS = [
    # the envelope
    (decode_clock, bytes([0x81, 0x90, 0x00]),
     "clock: payload: a map key is an array, not a string"),
    (decode_clock, EXT, "clock: payload: ExtType 5 is not allowed"),
    (decode_clock, STAMP, "clock: t: expected a number, got Timestamp (ext -1)"),
    (decode_clock, b"\xc0" * (MAX_PAYLOAD_BYTES + 1),
     "clock: payload: 1048577 bytes, over the 1048576-byte limit"),
    (decode_clock, b"", "clock: payload: not msgpack: Unpack failed: incomplete input"),
    (decode_clock, raw(tick=1) + b"\x00", "clock: payload: not msgpack: unpack(b) received "
                                          "extra data."),
    (decode_clock, b"\xc1", "clock: payload: not msgpack: FormatError"),
    (decode_clock, msgpack.packb([1, 2, 3]), "clock: payload: not a map but array"),
    (decode_clock, msgpack.packb(None), "clock: payload: not a map but nil"),
    (decode_clock, msgpack.packb({"tick": 1}), "clock: _v: missing (no schema version)"),
    (decode_clock, raw(_v=2, tick=1), "clock: _v: schema 2, expected 1"),
    (decode_clock, raw(_v=True, tick=1), "clock: _v: schema True, expected 1"),
    (decode_clock, raw(_v="1"), "clock: _v: schema '1', expected 1"),
    # ticks and numbers
    (decode_clock, raw(tick=2**63, t=0.0, **NO_POSES),
     "clock: tick: 9223372036854775808 is outside 0..9007199254740992"),
    (decode_clock, raw(tick=-1, t=0.0, **NO_POSES),
     "clock: tick: -1 is outside 0..9007199254740992"),
    (decode_clock, raw(tick=True, t=0.0, **NO_POSES), "clock: tick: expected an integer, got bool"),
    (decode_clock, raw(tick=1.0, t=0.0, **NO_POSES), "clock: tick: expected an integer, got float"),
    (decode_clock, raw(t=0.0, **NO_POSES), "clock: tick: missing"),
    (decode_clock, raw(tick=1, t=-0.05, **NO_POSES), "clock: t: -0.05 s is negative"),
    (decode_clock, raw(tick=1, t=math.inf, **NO_POSES), "clock: t: not a finite number"),
    (cmd_f1, raw(tick=1, t=0.0, v_lin=math.nan, omega=0.0), "cmd/f1: v_lin: not a finite number"),
    (cmd_f1, raw(tick=1, t=0.0, v_lin=0.0, omega=-math.inf), "cmd/f1: omega: not a finite number"),
    (cmd_f1, raw(tick=1, t=0.0, v_lin=False, omega=0.0),
     "cmd/f1: v_lin: expected a number, got bool"),
    (cmd_f1, raw(tick=1, t=0.0, v_lin="fast", omega=0.0),
     "cmd/f1: v_lin: expected a number, got string"),
    (cmd_f1, raw(tick=1, t=0.0, v_lin=0.1), "cmd/f1: omega: missing"),
    (cmd_f1, raw(tick=1, t=0.0, v_lin=-0.61, omega=0.0), "cmd/f1: v_lin: -0.61 m/s is beyond ±0.6"),
    (cmd_f1, raw(tick=1, t=0.0, v_lin=0.0, omega=20), "cmd/f1: omega: 20.0 rad/s is beyond ±2.0"),
    (cmd_f1, raw(tick=10, t=0.5, v_lin=0.0, omega=0.0, obs_tick=11),
     "cmd/f1: obs_tick: 11 is outside -1..10"),
    (cmd_f1, raw(tick=10, t=0.5, v_lin=0.0, omega=0.0, obs_tick=None),
     "cmd/f1: obs_tick: expected an integer, got nil"),
    (cmd_f1, raw(tick=10, t=0.5, v_lin=0.0, omega=0.0, rx={"dropped": 1, "delay": 0.1}),
     "cmd/f1: rx.dropped: expected true or false, got integer"),
    (cmd_f1, raw(tick=10, t=0.5, v_lin=0.0, omega=0.0, rx={"dropped": True}),
     "cmd/f1: rx.delay: missing"),
    # containers, ids, arity, caps
    (decode_clock, raw(tick=1, t=0.0, ids=["f 1"], xyt=bits((0.0, 0.0, 0.0))),
     "clock: ids[0]: not a robot id: 'f 1' (want ^[A-Za-z0-9_]{1,64}$)"),
    (decode_clock, raw(tick=1, t=0.0, ids=["f1", "f1\n"], xyt=bits((0.0,) * 6)),
     "clock: ids[1]: not a robot id: 'f1\\n' (want ^[A-Za-z0-9_]{1,64}$)"),
    (decode_clock, raw(tick=1, t=0.0, ids=["x" * 65], xyt=bits((0.0, 0.0, 0.0))),
     "clock: ids[0]: not a robot id: '" + "x" * 38 + "… (want ^[A-Za-z0-9_]{1,64}$)"),
    (decode_clock, raw(tick=1, t=0.0, ids=[b"f1"], xyt=bits((0.0, 0.0, 0.0))),
     "clock: ids[0]: expected a robot id, got bin"),
    (decode_clock, raw(tick=1, t=0.0, ids=[{"f1": 1}], xyt=bits((0.0, 0.0, 0.0))),
     "clock: ids[0]: expected a robot id, got map"),
    (decode_clock, raw(tick=1, t=0.0, ids={"f1": 1}, xyt=bits((0.0, 0.0, 0.0))),
     "clock: ids: expected an array of robot ids, got map"),
    (decode_clock, raw(tick=1, t=0.0, ids=["f1", "f2", "f1"], xyt=bits((0.0,) * 9)),
     "clock: ids: f1 is listed twice"),
    (decode_clock, raw(tick=1, t=0.0, ids=["f1"], xyt=bits((0.0, 0.0))),
     "clock: xyt: 16 bytes, expected 24 (24 per robot of ids)"),
    (decode_clock, raw(tick=1, t=0.0, ids=["f1"], xyt=bits((0.0,) * 4)),
     "clock: xyt: 32 bytes, expected 24 (24 per robot of ids)"),
    (decode_clock, raw(tick=1, t=0.0, ids=["f1"], xyt="abc"),
     "clock: xyt: expected bin, got string"),
    (decode_clock, raw(tick=1, t=0.0, ids=["f1"], xyt=[0.0, 0.0, 0.0]),
     "clock: xyt: expected bin, got array"),
    (decode_clock, raw(tick=1, t=0.0, ids=["f1"]), "clock: xyt: missing"),
    (decode_clock, raw(tick=1, t=0.0, poses={"f1": [0.0, 0.0, 0.0]}),
     "clock: ids: missing"),  # the layout before the poses were packed
    (decode_clock, raw(tick=1, t=0.0, ids=["f1", "f2"], xyt=bits((0.0, 0.0, 0.0, 1.0, 2.0,
                                                                  math.nan))),
     "clock: xyt.f2[2]: not a finite number"),
    (decode_clock, raw(tick=1, t=0.0, ids=["f1"], xyt=bits((-math.inf, 0.0, 0.0))),
     "clock: xyt.f1[0]: not a finite number"),
    (decode_clock, raw(tick=1, t=0.0, ids=[f"r{i}" for i in range(MAX_ROBOTS + 1)],
                       xyt=bits((0.0,) * 3 * (MAX_ROBOTS + 1))),
     "clock: ids: 10001 robots, over the cap of 10000"),
    (spawn_j1, raw(id="j1", start=[1.0, 2.0], d=1.0, phi=0.0),
     "spawn: start: expected [x, y, theta], got 2 elements"),
    (spawn_j1, raw(id="", start=[1.0, 2.0, 0.0], d=1.0, phi=0.0),
     "spawn: id: not a robot id: '' (want ^[A-Za-z0-9_]{1,64}$)"),
    (spawn_j1, raw(id=7, start=[1.0, 2.0, 0.0], d=1.0, phi=0.0),
     "spawn: id: expected a robot id, got integer"),
    (spawn_j1, raw(id="j1", start=[1.0, 2.0, 0.0], d=0, phi=0.0),
     "spawn: d: must be > 0 (got 0.0)"),
    (spawn_j1, raw(id="j1", start=[1.0, 2.0, 0.0], d=1.0, phi=math.inf),
     "spawn: phi: not a finite number"),
    (decode_spawn_reply, raw(ok=True, rejoin=False), "spawn reply: tick: missing"),
    (decode_spawn_reply, raw(ok=False), "spawn reply: reason: missing"),
    (decode_spawn_reply, raw(ok=1, reason="x"), "spawn reply: ok: expected true or false, got "
                                                "integer"),
    (decode_plan_reply, raw(t=0.0, robot="leader", points=[]),
     "plan: points: expected a non-empty array of [x, y], got 0 elements"),
    (decode_plan_reply, raw(t=0.0, robot="leader", points=[[1.0, 2.0, 3.0]]),
     "plan: points[0]: expected [a, b], got 3 elements"),
    (lambda d: decode_path(d, "leader"), raw(t=0.0, robot="f1", points=[[1.0, 2.0]]),
     "path/leader: robot: 'f1' published on the key of 'leader'"),
    (decode_snapshot, snapshot_payload(run="swarm/**"),
     "snapshot: run: not a run id: 'swarm/**' (a key chunk: no / * $ ? #)"),
    (decode_snapshot, snapshot_payload(live=["leader"]),
     "snapshot: live[0]: expected role/robot, got 'leader'"),
    (decode_snapshot, snapshot_payload(slots={"f1": [-1.0, 0.0]}),
     "snapshot: slots.f1[0]: slot distance must be > 0 (got -1.0)"),
    (decode_done, encode({"t": 1.0, "tick": 20, **done_body(min_separation_m=math.nan)}),
     "event/done: min_separation_m: not a finite number"),
    (decode_done, encode({"t": 1.0, "tick": 20, **done_body(min_separation_m=-math.inf)}),
     "event/done: min_separation_m: not a finite number"),
    (decode_done, encode({"t": 1.0, "tick": 20, **done_body(collisions=[{"tick": 1}])}),
     "event/done: collisions[0].time_s: missing"),
    (lambda d: decode_event(d, "done"), encode({"t": 1.0, "tick": 20, **done_body(ticks="x")}),
     "event/done: ticks: expected an integer, got string"),
    (decode_end, raw(t=1.0), "lockstep/end: tick: missing"),
    (decode_end, raw(t=1.0, tick=-3), "lockstep/end: tick: -3 is outside 0..9007199254740992"),
    (decode_end, raw(t=1.0, tick=3, poses=math.nan), "lockstep/end: poses: not a finite number"),
    # unknown fields: ignored, but plain
    (decode_clock, raw(tick=1, t=0.0, **POSES, note=math.nan),
     "clock: note: not a finite number"),
    (decode_clock, raw(tick=1, t=0.0, **POSES, note=b"\x00"),
     "clock: note: bin is not a plain msgpack value"),
    (decode_clock, msgpack.packb({"_v": 1, "tick": 1, "t": 0.0, **POSES,
                                  "when": msgpack.Timestamp(1, 0)}, datetime=False),
     "clock: when: Timestamp (ext -1) is not a plain msgpack value"),
    (decode_clock, raw(tick=1, t=0.0, **POSES, **{"x\ny": 1}),
     None),  # accepted: an unknown field's name may be any string
    (decode_clock, raw(tick=1, t=0.0, **POSES, **{"x\ny": math.inf}),
     "clock: x\\ny: not a finite number"),  # and a rejection naming it stays one line
    (decode_clock, msgpack.packb({"_v": 1, "tick": 1, "t": 0.0, **POSES, b"tick": 1}),
     "clock: payload: map key b'tick' is not a string"),
    (lambda d: decode_event(d, "collision"), raw(t=1.0, tick=2, a={1.5: 0}),
     "event/collision: payload: a map key is a float, not a string"),
    (lambda d: decode_event(d, "join"), raw(t=1.0, tick=2, pose=[0.0, math.inf, 0.0]),
     "event/join: pose[1]: not a finite number"),
    (lambda d: decode_event(d, "a b"), raw(t=1.0, tick=2),
     "event: key: not a robot id: 'a b' (want ^[A-Za-z0-9_]{1,64}$)"),
    (lambda d: decode_cmd(d, "a/b", 1.0, 1.0), raw(tick=1, t=0.0, v_lin=0.0, omega=0.0),
     "cmd: key: not a robot id: 'a/b' (want ^[A-Za-z0-9_]{1,64}$)"),
    # snapshots: a part's envelope; what it carries is checked whole (join_state)
    (state_world, raw(tick=1, t=0.0, part=0, parts=1), "state/world: data: missing"),
    (state_world, raw(tick=1, t=0.0, part=0, parts=1, data="x"),
     "state/world: data: expected bin of 1..16384 bytes, got string"),
    (state_world, raw(tick=1, t=0.0, part=0, parts=1, data=b"x" * 16385),
     "state/world: data: expected bin of 1..16384 bytes, got bin"),
    (state_world, raw(tick=1, t=0.0, part=1, parts=1, data=b"x"),
     "state/world: part: 1 is outside 0..0"),
    (state_world, raw(tick=1, t=0.0, part=0, parts=0, data=b"x"),
     "state/world: parts: 0 is outside 1..4096"),
    (lambda d: decode_state_part(d, "a*"), raw(tick=1, t=0.0, part=0, parts=1, data=b"x"),
     "state: key: not a robot id: 'a*' (want ^[A-Za-z0-9_]{1,64}$)"),
    (lambda d: join_state([decode_state_part(d, "f1")]),
     raw(tick=1, t=0.0, part=0, parts=1, data=b"\xc1"),
     "state/f1: payload: not msgpack: FormatError"),
    (lambda d: join_state([decode_state_part(d, "f1")]),
     raw(tick=1, t=0.0, part=0, parts=1, data=msgpack.packb({"_v": 2})),
     "state/f1: _v: not a snapshot map of schema 1: 2"),
    (lambda d: join_state([decode_state_part(d, "f1")]),
     raw(tick=1, t=0.0, part=0, parts=1, data=msgpack.packb({"_v": 1, "x": b"bin"})),
     "state/f1: x: bin is not a plain msgpack value"),
    (lambda d: decode_done(d), raw(t=1.0, tick=2, completed=True, reason="", ticks=2,
                                   sim_time_s=0.1, poses={}, slots={}, parked=[],
                                   collisions=[], min_separation_m=1.0,
                                   min_obstacle_clearance_m=1.0, counts={"clock": -1}),
     "event/done: counts['clock']: -1 is outside 0..9007199254740992"),
]


@pytest.mark.parametrize(("decoder", "data", "message"), REJECTIONS)
def test_rejections_name_key_field_and_reason(decoder, data, message):
    if message is None:
        decoder(data)
        return
    with pytest.raises(Rejected) as caught:
        decoder(data)
    assert str(caught.value) == message
    assert "\n" not in str(caught.value)


def test_rejected_carries_its_parts_and_survives_pickling():
    with pytest.raises(Rejected) as caught:
        cmd_f1(raw(tick=1, t=0.0, v_lin=math.nan, omega=0.0))
    exc = caught.value
    assert (exc.key, exc.field, exc.reason) == ("cmd/f1", "v_lin", "not a finite number")
    assert isinstance(exc, ValueError)
    again = pickle.loads(pickle.dumps(exc))
    assert (str(again), again.key, again.field) == (str(exc), "cmd/f1", "v_lin")
    assert "\n" not in str(Rejected("a\nb", "c\rd", "e\x1bf"))


def nested(levels: int) -> object:
    value: object = 0
    for _ in range(levels):
        value = [value]
    return value


def test_depth_limit_counts_the_payload_map_as_level_one():
    ok = raw(t=1.0, tick=2, deep=nested(MAX_DEPTH - 1))
    assert decode_event(ok, "join").body["deep"] is not None
    with pytest.raises(Rejected, match=r"nested deeper than 8 levels"):
        decode_event(raw(t=1.0, tick=2, deep=nested(MAX_DEPTH)), "join")
    with pytest.raises(Rejected, match=r"^event/join: deep\.a\.b(\[0\])+: nested deeper"):
        decode_event(raw(t=1.0, tick=2, deep={"a": {"b": nested(MAX_DEPTH - 2)}}), "join")


def test_unknown_fields_are_ignored():
    data = raw(tick=4, t=0.2, v_lin=0.1, omega=0.0, obs_tick=3, hint={"why": ["x", 1]})
    assert cmd_f1(data) == m.CmdMsg(4, 0.2, 0.1, 0.0, 3, None)
    assert decode_clock(raw(tick=1, t=0.0, **POSES, future=1)).poses == {
        "leader": (0.0, 0.0, 0.0)}


def test_tick_window_is_inclusive():
    data = clock_msg(7, 0.35, {"leader": (0.0, 0.0, 0.0)})
    assert decode_clock(data, tick_window=(7, 7)).tick == 7
    assert decode_clock(data, tick_window=(5, 9)).tick == 7
    for window in ((8, 9), (0, 6)):
        with pytest.raises(Rejected) as caught:
            decode_clock(data, tick_window=window)
        assert str(caught.value) == f"clock: tick: 7 is outside the window {window[0]}..{window[1]}"
    with pytest.raises(Rejected, match=r"^cmd/f1: tick: 3 is outside the window 4\.\.4$"):
        decode_cmd(cmd_msg(3, 0.15, 0.0, 0.0), "f1", 1.0, 1.0, tick_window=(4, 4))


def test_speed_bound_is_inclusive():
    assert cmd_f1(cmd_msg(1, 0.05, -0.6, 2.0)).v_lin == -0.6
    assert decode_cmd(cmd_msg(1, 0.05, 1e6, -1e6), "f1", math.inf, math.inf).v_lin == 1e6


def test_an_overflowing_sum_of_finite_poses_is_no_rejection():
    """The clock's fast path sums the coordinates; a sum that overflows must not refuse."""
    huge = {"a": (1e308, 1e308, 1e308), "b": (1e308, 0.0, 0.0)}
    assert decode_clock(clock_msg(1, 0.05, huge)).poses == huge


@settings(max_examples=300)
@given(st.binary(max_size=64))
def test_garbage_is_rejected_or_decoded(data):
    for decoder in (decode_clock, cmd_f1, spawn_j1, decode_snapshot,
                    lambda d: decode_event(d, "done"), lambda d: decode_pose(d, "f1"),
                    m.decode_poses):
        try:
            decoder(data)
        except Rejected as exc:
            assert "\n" not in str(exc)


msgpack_values = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**63), 2**64 - 1)
    | st.floats() | st.text(max_size=4) | st.binary(max_size=4),
    lambda inner: st.lists(inner, max_size=4)
    | st.dictionaries(st.text(max_size=3) | st.binary(max_size=3), inner, max_size=4),
    max_leaves=20)
FIELDS = st.sampled_from(["_v", "tick", "t", "poses", "robots", "v_lin", "omega", "x", "y", "theta",
                          "id", "start", "d", "phi", "ok", "points", "robot", "rx", "obs_tick"])


@settings(max_examples=300)
@given(st.dictionaries(FIELDS, msgpack_values, max_size=8), st.booleans())
def test_wrong_shapes_raise_only_rejected(fields, versioned):
    data = msgpack.packb({**fields, **({"_v": 1} if versioned else {})}, use_bin_type=True)
    for decoder in (decode_clock, cmd_f1, spawn_j1, decode_spawn_reply,
                    decode_plan_reply, lambda d: decode_pose(d, "f1"), m.decode_poses,
                    lambda d: decode_event(d, "stale")):
        with contextlib.suppress(Rejected):
            decoder(data)


# -- RejectCounter -------------------------------------------------------------
class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_reject_counter_reports_once_per_interval_with_the_count():
    clock, reports = FakeClock(), []
    counter = RejectCounter(lambda *a: reports.append(a), interval_s=10.0, clock=clock)
    a, b = Rejected("cmd/f1", "v_lin", "not a finite number"), Rejected("clock", "t", "missing")
    counter.count(a, "peer1")
    counter.count(a, "peer1")
    counter.count(a, "peer1")
    counter.count(b, "peer1")  # another pair: its own budget
    counter.count(a, "peer2")
    assert [(k, s, n) for k, s, n, _ in reports] == [("cmd/f1", "peer1", 1), ("clock", "peer1", 1),
                                                     ("cmd/f1", "peer2", 1)]
    clock.now += 9.9
    counter.count(a, "peer1")
    assert len(reports) == 3
    clock.now += 0.1
    counter.count(a, "peer1")
    assert reports[-1][:3] == ("cmd/f1", "peer1", 4) and str(reports[-1][3]) == str(a)
    assert reports[-1][3].__traceback__ is None  # no caller frames kept alive
    counter.count(a, "peer1")
    counter.flush()
    assert reports[-1][:3] == ("cmd/f1", "peer1", 1)
    counter.flush()
    assert len(reports) == 5
    assert counter.totals == {("cmd/f1", "peer1"): 6, ("clock", "peer1"): 1,
                              ("cmd/f1", "peer2"): 1}


def test_reject_counter_folds_a_flood_of_pairs():
    reports: list[tuple[object, ...]] = []
    counter = RejectCounter(lambda *a: reports.append(a), clock=FakeClock(), max_pairs=2)
    for i in range(5):
        counter.count(Rejected(f"cmd/r{i}", "tick", "missing"))
    assert counter.totals == {("cmd/r0", ""): 1, ("cmd/r1", ""): 1, ("*", "*"): 3}
    assert [r[:3] for r in reports] == [("cmd/r0", "", 1), ("cmd/r1", "", 1), ("*", "*", 1)]


def test_a_valid_pose_message_on_the_bus_is_refused_but_reads_in_a_log():
    """World never puts ``pose/<robot>``: the bus readers refuse even a well-formed one
    (a forged pose would reach the log), while a log's pose decodes."""
    data = pose_msg(5, 0.25, (1.0, 2.0, 0.0), {"cmd_tick": 4})
    with pytest.raises(Rejected) as exc:
        m.decode_for_key(["pose", "f1"], data)
    assert str(exc.value) == "pose/f1: key: not a key of the bus (world sends poses)"
    assert decode_pose(data, "f1").x == 1.0
    poses = codec.poses_msg(5, 0.25, {"f1": (1.0, 2.0, 0.0)}, {"f1": {"cmd_tick": 4}})
    assert m.decode_for_key(["poses"], poses).robots["f1"] == decode_pose(data, "f1")
