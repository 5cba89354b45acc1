"""A foreign session floods a running swarm with malformed payloads: nothing breaks.

While exp7 runs distributed, a client of the run's router puts payloads that are
invalid by construction (hypothesis, derandomized) on every key of the run and
sends malformed spawn requests. The run must end as if nobody had been there:
exit 0, the pose stream equal to the in-process run bit for bit, every node's
count of refused payloads equal to what it was sent, and the MCAP valid with
every clean message in it.
"""

from __future__ import annotations

import functools
import json
import math
import struct
import time

import msgpack
import zenoh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarm.bus.session import open_session
from swarm.nodes.admission import SPAWN_BURST
from swarm.nodes.world import VIEW_EVERY_S
from tests.integration.helpers import (
    assert_poses_equal_in_process,
    config_variant,
    load_result,
    start_swarm,
)
from tests.integration.test_resilience import finish, wait_for_ticks
from tests.tiers import liveness_s

ROBOTS = ["leader", "f1", "f2", "f3", "f4"]
#: The fields every message kind needs, with values of the right type.
SHAPES = {
    "clock": {"tick": 5, "t": 0.25, "ids": ["leader"], "xyt": struct.pack("<3d", 1.0, 2.0, 0.0)},
    "pose": {"tick": 5, "t": 0.25, "x": 1.0, "y": 2.0, "theta": 0.0},
    "poses": {"tick": 5, "t": 0.25, "robots": {"leader": {"x": 1.0, "y": 2.0, "theta": 0.0}}},
    "notes": {"tick": 5, "t": 0.25, "notes": {"leader": {"cmd_tick": 4}}},  # the log's only
    "cmd": {"tick": 5, "t": 0.25, "v_lin": 0.1, "omega": 0.0},
    "cmds": {"tick": 5, "t": 0.25, "cmds": [["f1", msgpack.packb(
        {"_v": 1, "tick": 5, "t": 0.25, "v_lin": 0.1, "omega": 0.0})]]},
    "path": {"t": 0.0, "robot": "leader", "points": [[1.0, 2.0], [3.0, 4.0]]},
    "event": {"t": 0.25, "tick": 5},
    "lockstep": {"t": 0.25, "tick": 5},  # lockstep/end; lockstep/view gets clock-shaped ones
    "rejected": {"t": 0.25, "node": "world", "totals": {}, "reason": ""},
    "spawn": {"id": "j9", "start": [0.5, 2.5, 0.0], "d": 3.5, "phi": 0.0,
              "session": "ab12", "mark": "4242 1766650000.123\n"},
}


def pack(obj: object) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)


def _wrong_arity(draw, kind: str) -> dict:
    """A field of ``kind`` with the wrong number or shape of parts."""
    if kind in ("cmds", "poses"):  # an entry not [robot, bin] (of a relay in poses too)
        return {"cmds": draw(st.sampled_from([[["f1"]], [["f1", "not bin"]], [[7, b"\x80"]],
                                              {"f1": b"\x80"}]))}
    if kind == "clock":  # a bin too short, an id twice, a NaN inside the bin
        return draw(st.sampled_from([
            {"xyt": struct.pack("<2d", 1.0, 2.0)},
            {"ids": ["leader", "leader"], "xyt": struct.pack("<6d", *[0.0] * 6)},
            {"xyt": struct.pack("<3d", 1.0, math.nan, 0.0)}]))
    return {"start": [0.5, 2.5]}


@st.composite
def invalid_payload(draw, kind: str) -> bytes:
    """A payload for ``kind`` that every decoder of it must refuse (one defect each)."""
    base = {"_v": 1, **SHAPES[kind]}
    field = draw(st.sampled_from(sorted(SHAPES[kind])))
    defect = draw(st.sampled_from([
        "not_msgpack", "not_a_map", "list_key", "no_version", "ext", "nan", "inf",
        "string", "bool", "huge_tick", "missing", "oversize", "truncated", "arity"]))
    m = dict(base)
    if defect == "not_msgpack":
        return b"\xc1" + draw(st.binary(max_size=16))  # 0xc1 is never used by msgpack
    if defect == "not_a_map":
        return pack(draw(st.one_of(st.integers(), st.text(max_size=8),
                                   st.lists(st.integers(), max_size=3))))
    if defect == "list_key":
        return b"\x81\x90\x00"  # {[]: 0}
    if defect == "truncated":
        return pack(m)[:-1]
    if defect == "oversize":
        m["padding"] = "x" * (1 << 20)
    elif defect == "no_version":
        m["_v"] = draw(st.sampled_from([0, 2, "1", None]))
    elif defect == "ext":
        m[field] = msgpack.ExtType(draw(st.integers(0, 127)), b"\x00")
    elif defect == "missing":
        del m[field]
    elif defect == "huge_tick" and "tick" in m:
        m["tick"] = 2**63
    elif defect == "arity" and kind in ("clock", "spawn", "cmds", "poses"):
        m.update(_wrong_arity(draw, kind))
    else:  # a value of the wrong type or not finite, in a field that needs a number
        numeric = [k for k, v in SHAPES[kind].items() if isinstance(v, float)] or ["t"]
        target = draw(st.sampled_from(numeric))
        m[target] = {"nan": math.nan, "inf": math.inf, "string": "1.0",
                     "bool": True}.get(defect, -math.inf)
    return pack(m)


@functools.cache
def payloads(kind: str, n: int) -> tuple[bytes, ...]:
    """``n`` invalid payloads for ``kind``, the same on every run."""
    drawn: list[bytes] = []

    @settings(max_examples=n, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(invalid_payload(kind))
    def collect(data: bytes) -> None:
        drawn.append(data)

    collect()
    assert len(drawn) >= n
    if kind == "poses":  # world's relay rides in poses: one with a bad entry in it, always
        drawn[n - 1] = pack({"_v": 1, **SHAPES["poses"], "cmds": [["f1", "not bin"]]})
    return tuple(drawn[:n])


PER_KEY = 12


def test_a_flood_of_malformed_payloads_changes_nothing(tmp_path):
    # exp7 at --rate 2: 26 s of wall time for a flood and its queries of about 3 (on an
    # idle machine). With exp7's NEAR_GOAL (10 s) the run had converged and world had
    # gone before the flood's ninth spawn query, which no one answered then, on a
    # loaded machine (the integration tier and two busy loops on the 2 cores).
    cfg = config_variant(tmp_path, "exp7", {})
    run_dir = tmp_path / "run"
    proc = start_swarm("up", str(cfg), "--rate", f"{2 / liveness_s(1.0):g}",
                       "--out", str(run_dir))
    wait_for_ticks(run_dir)
    info = json.loads((run_dir / "run.json").read_text())
    prefix = f"swarm/{info['run_id']}"
    keys = {"clock": ["clock"], "poses": ["poses"], "notes": ["notes"],
            "pose": [f"pose/{r}" for r in ROBOTS],
            "cmd": [f"cmd/{r}" for r in ROBOTS], "cmds": ["cmds"], "path": ["path/leader"],
            "event": [f"event/{k}" for k in ("start", "done", "collision", "join", "leave")],
            "lockstep": ["lockstep/end", "lockstep/view"],
            "rejected": [f"rejected/{n}" for n in ("world", "f1", "recorder")]}
    sent: dict[str, int] = {}
    session = open_session("client", connect=[info["endpoint"]])
    views: list[int] = []  # world's, before the flood
    try:
        listening = session.declare_subscriber(f"{prefix}/lockstep/view",
                                               lambda _sample: views.append(1))
        began = time.monotonic()
        time.sleep(1.0)
        listening.undeclare()
        # world copies its clock to the launcher's view at most every VIEW_EVERY_S of
        # wall time (20 a second), not every tick (--rate 2: 40 a second)
        most = (time.monotonic() - began) / VIEW_EVERY_S + 2
        assert 0 < len(views) <= most, (len(views), most)
        for kind, leaves in keys.items():
            for leaf in leaves:
                shape = "clock" if leaf == "lockstep/view" else kind
                for data in payloads(shape, PER_KEY):
                    # BLOCK: the router must not drop them on a loaded machine
                    session.put(f"{prefix}/{leaf}", data,
                                congestion_control=zenoh.CongestionControl.BLOCK)
                    sent[leaf] = sent.get(leaf, 0) + 1
        assert PER_KEY <= SPAWN_BURST  # all read: none is refused unread as too many
        for k, data in enumerate(payloads("spawn", PER_KEY)):
            replies = list(session.get(f"{prefix}/spawn/j9", payload=data,
                                       timeout=liveness_s(5.0)))
            assert replies and replies[0].ok is not None, \
                f"no answer to spawn query {k} (the run still going: {proc.poll() is None})"
            assert msgpack.unpackb(replies[0].ok.payload.to_bytes())["ok"] is False
        for query in ("plan", "snapshot"):
            for data in payloads("spawn", 3):  # an unexpected payload is ignored
                assert list(session.get(f"{prefix}/{query}", payload=data, timeout=liveness_s(5.0)))
        time.sleep(0.5)
    finally:
        session.close()
    code, out = finish(proc)
    assert code == 0, out
    result = load_result(run_dir)
    assert result["completed"] and not result["collisions"] and result["parked"] == []

    # the run is the one nobody disturbed
    assert_poses_equal_in_process(run_dir / "run.mcap", cfg, info["run_id"])

    # every refusal counted where it happened, and nothing else
    n, rejected = PER_KEY, result["rejected"]
    every_key = {leaf.split("/")[0] for leaf in sent}
    assert every_key == set(keys)
    for robot in ROBOTS:
        assert rejected[robot] == {"clock": n, "lockstep/end": n}, (robot, rejected[robot])
    assert rejected["world"] == {**{f"cmd/{r}": n for r in ROBOTS}, "spawn": n}
    assert rejected["planner"] == {"event/start": n, "event/done": n}
    # the recorder hears commands only from world (cmds), which refused the bad ones,
    # and no clock (it makes each from world's poses: the controllers refused those);
    # pose/<robot> and notes (a channel of the log only) are no keys of the bus: nobody
    # listens there; lockstep/ is for the controllers and the launcher only. Of
    # rejected/<node> it reads a node's newest report only (each supersedes the last,
    # swarm.nodes.reports): one at least, at most all of them
    recorder = dict(rejected["recorder"])
    reports = {leaf: recorder.pop(leaf, 0) for leaf in sent if leaf.startswith("rejected/")}
    assert all(1 <= count <= n for count in reports.values()), reports
    assert recorder == {leaf: n for leaf in sent if leaf.split("/")[0] not in (
        "cmd", "pose", "lockstep", "rejected", "clock", "notes")}
    # the launcher shows only the newest clock of lockstep/view (a ring of one, read as
    # it redraws): it counts the bad ones it read, at most all of them, as clocks
    # (tests/unit/test_launcher_clock); the controllers refuse those on lockstep/end;
    # of the reports it reads the newest of each node too
    launcher = dict(rejected["launcher"])
    assert launcher.pop("lockstep/view", 0) <= n
    reports = {leaf: launcher.pop(leaf, 0) for leaf in sent if leaf.startswith("rejected/")}
    assert all(1 <= count <= n for count in reports.values()), reports
    assert launcher == {leaf: n for leaf in sent if leaf.split("/")[0] == "event"}
    assert result["rejected_total"] == sum(sum(v.values()) for v in rejected.values())
