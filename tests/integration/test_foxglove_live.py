"""Live viewing in Foxglove, seen by a plain WebSocket client of Foxglove's protocol.

Real processes (`swarm up --foxglove`, `swarm view`, `swarm log serve`) on free
ports; what the client decodes is compared with the run's own log afterwards.
"""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import time
from collections import defaultdict
from pathlib import Path

import pytest

from swarm.bus.codec import decode
from swarm.bus.session import ReservedPort
from swarm.config import load_config, to_scenario
from swarm.logs.foxglove import stamp
from swarm.logs.perrobot import per_robot_messages
from swarm.logs.reader import RunLog, iter_messages
from swarm.model.formation import robot_errors
from tests.conftest import CONFIGS
from tests.integration.foxglove_client import FoxgloveClient
from tests.integration.helpers import (
    assert_poses_equal_in_process,
    load_result,
    run_swarm,
    start_swarm,
)
from tests.tiers import liveness_s

EXP7 = str(CONFIGS / "exp7.toml")
ROBOTS = ["leader", "f1", "f2", "f3", "f4"]
POSES = [f"/foxglove/pose/{r}" for r in ROBOTS]
ERRORS = [f"/swarm/errors/{r}" for r in ROBOTS]


def stop(proc: subprocess.Popen | None, timeout_s: float = 30.0) -> int | None:
    """SIGINT (as Ctrl-C), then wait; SIGKILL if it outlives ``timeout_s``."""
    if proc is None:
        return None
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        proc.communicate(timeout=liveness_s(timeout_s))
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate(timeout=liveness_s(5))
    return proc.returncode


def count(client: FoxgloveClient, topic: str) -> int:
    return client.counts[topic]


def subscribe_when_advertised(client: FoxgloveClient, topics: list[str]) -> None:
    assert client.pump(lambda: set(topics) <= set(client.topics()), 30), sorted(client.topics())
    client.subscribe(sorted(client.topics()))


def bus_log(mcap: Path) -> tuple[dict, dict]:
    """The run's poses {(robot, log time ns): pose} and clocks {log time ns: poses}."""
    poses, clocks = {}, {}
    with RunLog(mcap) as log:
        for m in per_robot_messages(log, "swarm/*/pose/*"):
            msg = decode(m.data)
            poses[(m.topic.rsplit("/", 1)[1], m.log_time_ns)] = (msg["x"], msg["y"], msg["theta"])
    for m in iter_messages(mcap):
        if m.topic.startswith("swarm/") and m.topic.endswith("/clock"):
            clocks[m.log_time_ns] = decode(m.data)["poses"]
    return poses, clocks


def foxglove_log(mcap: Path) -> dict[tuple[str, int], set[bytes]]:
    out: dict[tuple[str, int], set[bytes]] = defaultdict(set)
    for m in iter_messages(mcap):
        if m.topic.startswith("/foxglove/"):
            out[(m.topic, m.log_time_ns)].add(m.data)
    return out


def assert_poses_are_the_bus_poses(client: FoxgloveClient, mcap: Path) -> None:
    """Every pose the client decoded is the bus pose of its robot at that tick, and
    every error is the paper's metric of that tick's clock."""
    poses, clocks = bus_log(mcap)
    sc = to_scenario(load_config(EXP7))
    matched = total = 0
    for m in client.messages:
        if m.topic in POSES:
            total += 1
            bus = poses.get((m.topic.rsplit("/", 1)[1], m.log_time_ns))
            if bus is None:
                continue  # published after the recorder stopped (the run was interrupted)
            matched += 1
            x, y, theta = bus
            assert m.json == {"timestamp": stamp(m.log_time_ns / 1e9), "frame_id": "world",
                              "pose": {"position": {"x": x, "y": y, "z": 0.0},
                                       "orientation": {"x": 0.0, "y": 0.0,
                                                       "z": math.sin(theta / 2),
                                                       "w": math.cos(theta / 2)}}}
        elif m.topic in ERRORS and m.log_time_ns in clocks:
            pose_map = {r: tuple(p) for r, p in clocks[m.log_time_ns].items()}
            d, a = robot_errors(sc.leader_goal, pose_map, sc.slot_map())[m.json["robot"]]
            assert (m.json["distance_error_m"], m.json["angle_error_rad"]) == (d, a)
    assert total >= 100 and matched >= 0.9 * total, (matched, total)


@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    """exp7 at --rate 1 with --foxglove, and `swarm view` of it from "another terminal":
    one client on each server, until every pose and error channel had 20 messages."""
    out = tmp_path_factory.mktemp("live") / "run"
    held = [ReservedPort(), ReservedPort()]  # until the servers listen (and after)
    up_port, view_port = (p.port for p in held)
    up = start_swarm("up", EXP7, "--rate", "1", "--foxglove", f"127.0.0.1:{up_port}",
                     "--out", str(out))
    view, clients = None, []
    try:
        deadline = time.monotonic() + liveness_s(30)
        while not (out / "run.json").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        view = start_swarm("view", str(out), "--port", str(view_port))
        for port, proc in ((up_port, up), (view_port, view)):
            clients.append(FoxgloveClient.connect(port, alive=lambda p=proc: p.poll() is None))
        # the path's channel too on swarm up's server: the viewer advertises it once it
        # has the path, which on a loaded machine came after the poses' channels, and a
        # client that had subscribed to what was advertised then never had it
        for c, extra in zip(clients, (["/foxglove/path"], []), strict=True):
            subscribe_when_advertised(c, POSES + ERRORS + extra)
        for c in clients:
            assert c.pump(lambda c=c: all(count(c, t) >= 20 for t in POSES + ERRORS), 30)
    finally:
        for c in clients:
            c.close()
        view_rc, up_rc = stop(view), stop(up)
        for p in held:
            p.close()
    return {"out": out, "up": clients[0], "view": clients[1], "up_rc": up_rc,
            "view_rc": view_rc}


def test_swarm_up_foxglove_serves_the_bus_poses(live_run):
    client = live_run["up"]
    assert live_run["up_rc"] == 130  # stopped with Ctrl-C once we had what we need
    assert {"foxglove.PoseInFrame", "foxglove.PosesInFrame", "foxglove.SceneUpdate",
            "swarm.RobotErrors"} <= {ch["schemaName"] for ch in client.channels.values()}
    errors_schema = json.loads(next(ch["schema"] for ch in client.channels.values()
                                    if ch["topic"] == "/swarm/errors/f1"))
    assert errors_schema["title"] == "swarm.RobotErrors"
    assert count(client, "/foxglove/path") >= 1  # sent once at the start, again on subscribe
    assert_poses_are_the_bus_poses(client, live_run["out"] / "run.mcap")


def test_swarm_view_serves_a_running_swarm(live_run):
    assert live_run["view_rc"] == 0
    assert_poses_are_the_bus_poses(live_run["view"], live_run["out"] / "run.mcap")


def test_the_viewer_changes_no_pose_and_a_client_that_never_reads_stalls_nothing(
        tmp_path, reserved_port):
    """The pose stream with a viewer equals the in-process run's bit for bit, and a
    client that subscribes to everything and then never reads (a 4 KiB socket buffer,
    a queue of one frame) does not hold the run up: it completes while the viewer keeps
    reading the bus to the run's last tick. (What the viewer costs in wall time is a
    benchmark's claim, tools/bench/bench_viewer.py --stalled: a wall-time bound here
    failed on a loaded machine.)"""
    port = reserved_port()
    proc = start_swarm("up", EXP7, "--foxglove", str(port), "--out", str(tmp_path / "viewed"))
    client = None
    try:
        client = FoxgloveClient.connect(port, max_queue=1, rcvbuf=4096,
                                        alive=lambda: proc.poll() is None)
        subscribe_when_advertised(client, POSES)
        proc.communicate(timeout=liveness_s(120))  # and never read again
    finally:
        if client is not None:
            client.close()
        stop(proc)
    assert proc.returncode == 0
    viewed = load_result(tmp_path / "viewed")
    assert viewed["completed"]
    assert_poses_equal_in_process(tmp_path / "viewed" / "run.mcap", Path(EXP7))
    log = (tmp_path / "viewed" / "logs" / "viewer.log").read_text()
    read, skipped, last = (int(x) for x in re.search(
        r"(\d+) messages read, .* (\d+) not converted .* last tick (\d+)", log).groups())
    assert skipped < 0.5 * read, log  # the client was subscribed for most of the run
    assert last == viewed["ticks"], log  # and the viewer read on to the end regardless


def test_in_process_run_serves_what_it_logs(tmp_path, reserved_port):
    port = reserved_port()
    out = tmp_path / "run"
    proc = start_swarm("up", EXP7, "--in-process", "--foxglove", str(port), "--rate", "10",
                       "--out", str(out))
    client = None
    try:
        client = FoxgloveClient.connect(port, alive=lambda: proc.poll() is None)
        # a channel is advertised on its first message: subscribing once the poses'
        # were there missed the error channels on a loaded machine
        subscribe_when_advertised(client, POSES + ERRORS)
        client.pump(lambda: proc.poll() is not None, 60)  # until the run ends its server
        proc.communicate(timeout=liveness_s(60))
    finally:
        if client is not None:
            client.close()
        stop(proc)
    assert proc.returncode == 0
    logged = foxglove_log(out / "run.mcap")
    served = [m for m in client.messages if m.topic.startswith("/foxglove/pose/")]
    assert served and all(m.payload in logged[(m.topic, m.log_time_ns)] for m in served)
    # every channel served (a client that reads slowly on a loaded machine is sent
    # fewer: the server drops the oldest for it, by design, so no count is promised)
    assert all(count(client, t) >= 1 for t in POSES + ERRORS), dict(client.counts)
    assert_poses_are_the_bus_poses(client, out / "run.mcap")


def test_log_serve_plays_the_file_and_seeks(tmp_path, reserved_port):
    out = tmp_path / "run"
    r = run_swarm("up", EXP7, "--in-process", "--out", str(out))
    assert r.returncode == 0, r.stderr
    mcap = out / "run.mcap"
    port = reserved_port()
    proc = start_swarm("log", "serve", str(mcap), "--rate", "10", "--port", str(port))
    client = None
    seek_ns = 50_000_000_000
    try:
        client = FoxgloveClient.connect(port, alive=lambda: proc.poll() is None)
        subscribe_when_advertised(client, POSES + ERRORS)  # playback starts now
        assert "playbackControl" in client.server_info["capabilities"]
        assert client.server_info["dataEndTime"] == {"sec": 52, "nsec": 550000000}
        assert client.pump(lambda: all(count(client, t) >= 20 for t in POSES + ERRORS), 10)
        before = len(client.messages)
        assert client.messages[-1].log_time_ns < 10e9
        sent = time.monotonic()
        client.playback(play=True, speed=10.0, seek_ns=seek_ns, request_id="seek-1")
        # at 10x, playing on from < 10 s to 50 s would take 4 s
        assert client.pump(lambda: client.messages[-1].log_time_ns >= seek_ns, 2.0)
        assert time.monotonic() - sent < 2.0
        after = [m.log_time_ns for m in client.messages[before:]]
        first = next(i for i, t in enumerate(after) if t >= seek_ns)
        assert all(t >= seek_ns for t in after[first:])
        assert any(b[0] == 0x05 and b.endswith(b"seek-1") for b in client.other_binary)
    finally:
        if client is not None:
            client.close()
        rc = stop(proc)
    assert rc == 0
    logged = foxglove_log(mcap)
    served = [m for m in client.messages if m.topic.startswith("/foxglove/")]
    assert len(served) >= 100
    assert all(m.payload in logged[(m.topic, m.log_time_ns)] for m in served)
    assert_poses_are_the_bus_poses(client, mcap)
