"""A follower controller written from docs/protocol.md alone: no import of swarm.

Run it against a run started with that follower left to you:

    swarm up configs/exp7.toml --external f2 --out runs/ext
    python examples/foreign_follower.py runs/ext f2

It reads the run's endpoint and id from RUN_DIR/run.json and its slot (d, φ behind
the leader) and speed limits from RUN_DIR/config.toml (the run's effective config,
which every node of the run reads), subscribes to the clock, to lockstep/end and to
world's token, declares its own, and answers every clock with a command for that
tick until the tick lockstep/end names. Its law is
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
import tomllib
from pathlib import Path

import msgpack
import zenoh

GAIN_PER_S = 0.5  # examples/my_law.py's k
IN_SLOT_M = 0.005
WAIT_S = 90.0  # the longest wait for a clock: world's start-up wait is 60 s


def session_config(run_dir: Path, run: dict, robot: str) -> zenoh.Config:
    """A client of the run's router, multicast scouting off (a secure run: its identity)."""
    if run.get("secure"):
        return zenoh.Config.from_file(str(run_dir / "secrets" / f"{robot}.json5"))
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([run["endpoint"]]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf


def slot_and_limits(config: dict, robot: str) -> tuple[float, float, float, float]:
    """(d m, φ rad, v_max m/s, ω_max rad/s) of follower ``robot`` of the config."""
    for i, f in enumerate(config.get("followers", [])):
        if (f.get("id") or f"f{i + 1}") == robot:
            if f.get("reference", "leader") != "leader":
                sys.exit(f"foreign_follower: {robot} keeps formation on {f['reference']}; "
                         "this one keeps it on the leader only")
            apf = config.get("apf", {})
            return f["d"], f["phi"], apf.get("v_max", 0.6), apf.get("omega_max", 2.0)
    sys.exit(f"foreign_follower: {robot} is no follower of the run's config")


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


def drive(session: zenoh.Session, prefix: str, robot: str, config: dict) -> int:
    """Answer every clock that holds ``robot`` until the run's last tick; the exit code."""
    d, phi, v_max, omega_max = slot_and_limits(config, robot)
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
                kind, body = inbox.get(timeout=WAIT_S)
            except queue.Empty:
                print(f"foreign_follower: no clock for {WAIT_S:g} s", file=sys.stderr)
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
    config = tomllib.loads((run_dir / "config.toml").read_text())
    with zenoh.open(session_config(run_dir, run, robot)) as session:
        return drive(session, f"swarm/{run['run_id']}", robot, config)


if __name__ == "__main__":
    sys.exit(main())
