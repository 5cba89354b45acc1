"""Raw zenoh lockstep, no framework: the baseline of bench_bus.py.

    python raw_lockstep.py world ENDPOINT N TICKS [WORLD_ENDPOINT]   # prints start, ticks/s
    python raw_lockstep.py ctrl ENDPOINT ID [WORLD_ENDPOINT]
    python raw_lockstep.py method-world CONFIG ENDPOINT TICKS [WORLD_ENDPOINT]
    python raw_lockstep.py method-ctrl CONFIG ENDPOINT ROBOT [WORLD_ENDPOINT]

The same message pattern as a swarm run: per tick the world publishes a clock
message carrying every pose (packed: the ids and one bin of float64 x, y, θ),
then one poses message with every robot's pose (msgpack), and waits for one
command from each of N controllers, which answer every clock.
Plain zenoh: default FIFO-channel subscribers, blocking recv, no framework; the
session settings that change the transport are swarm's (no multicast scouting,
shared memory off: a clock of 128 followers passes zenoh's 3 KB threshold). With
WORLD_ENDPOINT, the direct links of ``swarm up --topology direct``: world and the
controllers are peers (gossip off), world listens on WORLD_ENDPOINT and each
controller links to it besides the router. With RAW_LOW_LATENCY=1 in the
environment those peers ask for zenoh's low-latency transport as swarm's lockstep
peers do (``swarm.bus.session.LOW_LATENCY``): what plain zenoh gains from it.

``method-world`` / ``method-ctrl``: the same plain zenoh rounds, running the paper's
method of CONFIG with swarm's model layer (nothing of its bus, nodes or launcher):
each controller computes its robot's command from the clock's poses (the leader's
go-to-pose law along its A* path, a follower's Algorithm 1), and world integrates
eq. (1) and checks contacts (``World.step``, ``World.check_collisions``). What it
leaves out is the framework's own work: checking every payload, the fault layer,
the paper's errors, relaying the commands for the log, liveliness and the watchdog.
World prints, after its ticks/s, the final poses as JSON: with no faults they are
``swarm up``'s, bit for bit (bench_bus checks it), so both sides did the same work.
"""

from __future__ import annotations

import json
import os
import struct
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import msgpack
import zenoh

if TYPE_CHECKING:
    from swarm.model.scenario import Scenario


def session(connect: list[str], listen: list[str] | None = None) -> zenoh.Session:
    """A client of ``connect``; with ``listen`` (a list, maybe empty) a peer that links
    to exactly ``connect`` and listens on exactly ``listen``."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"' if listen is None else '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("transport/shared_memory/enabled", "false")  # as swarm's sessions
    if listen is not None and os.environ.get("RAW_LOW_LATENCY") == "1":
        conf.insert_json5("transport/unicast/lowlatency", "true")
        conf.insert_json5("transport/unicast/qos/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps(connect))
    if listen is not None:
        conf.insert_json5("listen/endpoints", json.dumps(listen))
        conf.insert_json5("scouting/gossip/enabled", "false")
        conf.insert_json5("scouting/delay", "0")
        conf.insert_json5("connect/timeout_ms", "-1")
        conf.insert_json5("connect/retry", json.dumps(
            {"period_init_ms": 50, "period_max_ms": 500, "period_increase_factor": 2}))
    return zenoh.open(conf)


def pub(s: zenoh.Session, key: str) -> zenoh.Publisher:
    return s.declare_publisher(key, express=True, congestion_control=zenoh.CongestionControl.BLOCK)


@contextmanager
def world_links(endpoint: str, world_endpoint: str | None, n: int
                ) -> Iterator[tuple[zenoh.Subscriber, zenoh.Publisher, zenoh.Publisher]]:
    """World's session once all ``n`` controllers are there: (the commands'
    subscriber, the clock's publisher, the poses' publisher)."""
    with session([endpoint], None if world_endpoint is None else [world_endpoint]) as s:
        cmd_sub = s.declare_subscriber("raw/cmd/*")
        alive = s.liveliness().declare_subscriber("raw/alive/*", history=True)
        clock = pub(s, "raw/clock")
        poses_pub = pub(s, "raw/poses")
        seen = set()
        while len(seen) < n:
            seen.add(str(alive.recv().key_expr))
        print("start", flush=True)  # the lockstep begins (bench_bus --cpu samples from here)
        yield cmd_sub, clock, poses_pub


def answer_clocks(endpoint: str, robot: str, world_endpoint: str | None,
                  command: Callable[[dict[str, Any]], tuple[float, float]]) -> None:
    """A controller: answer every clock ``m`` with ``command(m)`` (v, ω) until the last."""
    with session([endpoint] if world_endpoint is None else [endpoint, world_endpoint],
                 None if world_endpoint is None else []) as s:
        sub = s.declare_subscriber("raw/clock")
        out = pub(s, f"raw/cmd/{robot}")
        token = s.liveliness().declare_token(f"raw/alive/{robot}")
        for sample in sub:
            m = msgpack.unpackb(sample.payload.to_bytes())
            if m["tick"] < 0:
                break
            v, w = command(m)
            out.put(msgpack.packb({"_v": 1, "tick": m["tick"], "t": m["t"], "v_lin": v,
                                   "omega": w}))
        token.undeclare()


def world(endpoint: str, n: int, ticks: int, world_endpoint: str | None) -> None:
    robots = ["leader"] + [f"f{i + 1}" for i in range(n - 1)]
    poses = {r: [0.1 * i, 0.2 * i, 0.3] for i, r in enumerate(robots)}
    xyt = struct.pack(f"<{3 * n}d", *(v for p in poses.values() for v in p))
    with world_links(endpoint, world_endpoint, n) as (cmd_sub, clock, poses_pub):
        t0 = time.perf_counter()
        for k in range(ticks + 1):
            clock.put(msgpack.packb({"_v": 1, "tick": k if k < ticks else -1, "t": k * 0.05,
                                     "ids": robots, "xyt": xyt}, use_bin_type=True))
            poses_pub.put(msgpack.packb({"_v": 1, "tick": k, "t": k * 0.05, "robots": {
                r: {"x": p[0], "y": p[1], "theta": p[2]} for r, p in poses.items()}}))
            if k == ticks:
                break
            for _ in range(n):
                msgpack.unpackb(cmd_sub.recv().payload.to_bytes())
        print(ticks / (time.perf_counter() - t0))


def ctrl(endpoint: str, rid: str, world_endpoint: str | None) -> None:
    answer_clocks(endpoint, rid, world_endpoint, lambda _m: (0.1, 0.0))


def method_scenario(config: str) -> Scenario:
    """The scenario of CONFIG, if the method runs it as ``swarm up`` does: no scheduled
    joins, no network faults, no noise (the raw rounds have none of those layers)."""
    from swarm.config import load_config, to_scenario
    from swarm.model.faults import FaultPlan

    sc = to_scenario(load_config(config))
    if sc.joins or sc.noise.observes or sc.noise.actuates or \
            sc.faults != FaultPlan(staleness_s=sc.faults.staleness_s):
        sys.exit(f"raw_lockstep: {config}: the method's raw rounds take no joins, "
                 "faults or noise")
    return sc


def method_world(config: str, endpoint: str, ticks: int, world_endpoint: str | None) -> None:
    from swarm.model.posetable import PoseTable
    from swarm.model.world import World

    sc = method_scenario(config)
    if ticks != sc.max_ticks:
        sys.exit(f"raw_lockstep: {config} ends after {sc.max_ticks} ticks, not {ticks}")
    w = World.from_scenario(sc)
    robots = list(w.poses)
    with world_links(endpoint, world_endpoint, len(robots)) as (cmd_sub, clock, poses_pub):
        t0 = time.perf_counter()
        for k in range(ticks + 1):
            w.check_collisions()
            clock.put(msgpack.packb({"_v": 1, "tick": k if k < ticks else -1, "t": w.time,
                                     "ids": robots, "xyt": PoseTable.pack(w.poses)},
                                    use_bin_type=True))
            poses_pub.put(msgpack.packb({"_v": 1, "tick": k, "t": w.time, "robots": {
                r: {"x": p[0], "y": p[1], "theta": p[2]} for r, p in w.poses.items()}}))
            if k == ticks:
                break
            commands = {}
            for _ in robots:
                sample = cmd_sub.recv()
                m = msgpack.unpackb(sample.payload.to_bytes())
                commands[str(sample.key_expr).rsplit("/", 1)[1]] = (m["v_lin"], m["omega"])
            w.step(commands)
        print(ticks / (time.perf_counter() - t0))
        print(json.dumps({r: list(p) for r, p in w.poses.items()}))


def method_ctrl(config: str, endpoint: str, robot: str, world_endpoint: str | None) -> None:
    from swarm.model.controllers import FollowerController, make_leader, plan_for
    from swarm.model.posetable import PoseTable
    from swarm.model.runtime import Policy

    sc = method_scenario(config)
    policy: Policy
    if robot == "leader":
        leader = make_leader(sc, plan_for(sc))
        policy = lambda poses: leader.command(poses["leader"])  # noqa: E731 (as runtime's)
    else:
        policy = FollowerController.for_robot(sc, robot).command
    known: tuple[list[str], tuple[str, ...], dict[str, int]] = ([], (), {})

    def command(m: dict[str, Any]) -> tuple[float, float]:
        nonlocal known
        if m["ids"] != known[0]:  # the ids of the last clock: kept, as swarm's decoder does
            ids = tuple(m["ids"])
            known = (m["ids"], ids, {r: i for i, r in enumerate(ids)})
        return policy(PoseTable.from_bytes(known[1], m["xyt"], known[2]))

    answer_clocks(endpoint, robot, world_endpoint, command)


if __name__ == "__main__":
    if sys.argv[1] in ("method-world", "method-ctrl"):
        sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # swarm's model layer
        run = method_world if sys.argv[1] == "method-world" else method_ctrl
        run(sys.argv[2], sys.argv[3], int(sys.argv[4]) if run is method_world else sys.argv[4],
            sys.argv[5] if len(sys.argv) > 5 else None)
    elif sys.argv[1] == "world":
        world(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]),
              sys.argv[5] if len(sys.argv) > 5 else None)
    else:
        ctrl(sys.argv[2], sys.argv[3], sys.argv[4] if len(sys.argv) > 4 else None)
