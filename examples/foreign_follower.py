"""A follower controller written from docs/protocol.md alone: no import of swarm.

Run it against a run started with that follower left to you:

    swarm up configs/exp7.toml --external f2 --out runs/ext
    python examples/foreign_follower.py runs/ext f2

It reads the run's endpoint and id from RUN_DIR/run.json, asks world's snapshot for
its slot (d, φ behind the leader) and the config's speed limits, subscribes to the
clock and to lockstep/end, declares its liveliness token, and answers every clock
with a command for that tick until the tick lockstep/end names. Its law is
examples/my_law.py's (drive at the slot, slowing as the heading error grows; in
the slot, turn onto the leader's heading), written again in plain Python: a run
with it equals, bit for bit, the in-process run with that law on the robot
(tests/integration/test_foreign_follower.py). Its commands carry a field of its
own, ``by``: a receiver ignores fields it does not know (docs/protocol.md), and
the log shows where each came from.

Needs only `pip install eclipse-zenoh msgpack` (a secure run: its RUN_DIR/secrets/).
"""

import json
import math
import queue
import struct
import sys
import time
import tomllib
from pathlib import Path

import msgpack
import zenoh

GAIN_PER_S = 0.5  # examples/my_law.py's k
IN_SLOT_M = 0.005
STARTUP_S = 60.0  # how long to wait for world (its snapshot), and between two clocks


def session_config(run_dir: Path, run: dict, robot: str) -> zenoh.Config:
    """A client of the run's router, multicast scouting off (a secure run: its identity)."""
    if run.get("secure"):
        return zenoh.Config.from_file(str(run_dir / "secrets" / f"{robot}.json5"))
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([run["endpoint"]]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf


def snapshot(session: zenoh.Session, prefix: str) -> dict:
    """World's snapshot reply, asked until world answers."""
    deadline = time.monotonic() + STARTUP_S
    while time.monotonic() < deadline:
        for reply in session.get(f"{prefix}/snapshot", timeout=2.0):
            if reply.ok is not None:
                return msgpack.unpackb(reply.ok.payload.to_bytes(), raw=False)
        time.sleep(0.2)
    sys.exit(f"foreign_follower: no answer from world on {prefix}/snapshot")


def decode_clock(data: bytes) -> tuple[int, float, dict]:
    """(tick, t, id -> (x, y, θ)): ``ids`` and the packed little-endian float64 ``xyt``."""
    msg = msgpack.unpackb(data, raw=False)
    if msg.get("_v") != 1:
        raise ValueError("not a schema-1 payload")
    ids, xyt = msg["ids"], msg["xyt"]
    values = struct.unpack(f"<{3 * len(ids)}d", xyt)
    return msg["tick"], msg["t"], {r: values[3 * i:3 * i + 3] for i, r in enumerate(ids)}


def go_to_slot(me: tuple, leader: tuple, d: float, phi: float) -> tuple[float, float]:
    """(v m/s, ω rad/s): the slot is p_L − d [cos(θ_L − φ), sin(θ_L − φ)]."""
    angle = leader[2] - phi
    sx, sy = leader[0] - d * math.cos(angle), leader[1] - d * math.sin(angle)
    x, y, theta = me
    rho = math.hypot(sx - x, sy - y)
    if rho < IN_SLOT_M:
        return 0.0, 2.0 * math.remainder(leader[2] - theta, math.tau)
    err = math.remainder(math.atan2(sy - y, sx - x) - theta, math.tau)
    return GAIN_PER_S * rho * max(0.0, math.cos(err)), 2.0 * err


def clamp(value: float, limit: float) -> float:
    """Into [−limit, limit], as world clamps what it applies (so its clamp changes nothing)."""
    value = value if value < limit else limit
    return value if value > -limit else -limit


def drive(session: zenoh.Session, prefix: str, robot: str) -> int:
    snap = snapshot(session, prefix)
    d, phi = snap["slots"][robot]
    apf = tomllib.loads(snap["config"]).get("apf", {})
    v_max, omega_max = apf.get("v_max", 0.6), apf.get("omega_max", 2.0)
    inbox: queue.Queue = queue.Queue()
    subs = [session.declare_subscriber(f"{prefix}/clock",
                                       lambda s: inbox.put(("clock", s.payload.to_bytes()))),
            session.declare_subscriber(f"{prefix}/lockstep/end",
                                       lambda s: inbox.put(("end", s.payload.to_bytes()))),
            session.liveliness().declare_subscriber(
                f"{prefix}/alive/world/*",
                lambda s: inbox.put(("world", s.kind == zenoh.SampleKind.DELETE)))]
    pub = session.declare_publisher(f"{prefix}/cmd/{robot}", express=True,
                                    congestion_control=zenoh.CongestionControl.BLOCK)
    token = session.liveliness().declare_token(f"{prefix}/alive/follower/{robot}")
    last, end, answered = -1, None, 0
    try:
        while end is None or last < end:
            try:
                kind, body = inbox.get(timeout=STARTUP_S)
            except queue.Empty:
                print(f"foreign_follower: no clock for {STARTUP_S:g} s", file=sys.stderr)
                return 1
            if kind == "world" and body:
                print("foreign_follower: world is gone", file=sys.stderr)
                return 1
            if kind == "end":
                end = msgpack.unpackb(body, raw=False)["tick"]
            if kind != "clock":
                continue
            tick, t, poses = decode_clock(body)
            if tick <= last or robot not in poses or "leader" not in poses:
                continue
            last = tick
            v, omega = go_to_slot(poses[robot], poses["leader"], d, phi)
            pub.put(msgpack.packb({"_v": 1, "tick": tick, "t": t, "v_lin": clamp(v, v_max),
                                   "omega": clamp(omega, omega_max), "obs_tick": tick,
                                   "by": "examples/foreign_follower.py"}))
            answered += 1
    finally:
        token.undeclare()
        for sub in subs:
            sub.undeclare()
    print(f"foreign_follower: {robot} answered {answered} clocks, up to tick {last}")
    return 0


def main() -> int:
    if len(sys.argv) != 3:
        sys.exit("usage: foreign_follower.py RUN_DIR ROBOT")
    run_dir, robot = Path(sys.argv[1]), sys.argv[2]
    run = json.loads((run_dir / "run.json").read_text())
    with zenoh.open(session_config(run_dir, run, robot)) as session:
        return drive(session, f"swarm/{run['run_id']}", robot)


if __name__ == "__main__":
    sys.exit(main())
