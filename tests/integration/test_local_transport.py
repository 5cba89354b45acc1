"""With --local-transport unix the processes a launcher starts reach its router over a
private Unix socket, and so do the user's others (the router has no TCP listener);
with --topology direct (the default) world and the controllers also link to each
other; the pose stream is the same every way."""

from __future__ import annotations

import json
import os
import stat
import time
from pathlib import Path

import pytest

from swarm.bus.keys import Keys
from swarm.bus.session import open_session
from tests.integration.helpers import (
    NEAR_GOAL,
    assert_poses_equal_in_process,
    at_once,
    config_variant,
    kill_if_running,
    run_swarm,
    start_swarm,
    zenoh_runtimes,
)
from tests.tiers import liveness_s

#: exp7's controllers: the leader and four followers.
EXP7_CONTROLLERS = 5


@pytest.fixture
def exp7(tmp_path) -> Path:
    """exp7 with NEAR_GOAL: converged at t = 19.45 s, 10 s of wall time at --rate 2 for
    a test to look at the running swarm's links."""
    return config_variant(tmp_path, "exp7", NEAR_GOAL)


def tcp_links_accepted_on(port: int) -> int:
    """Established TCP connections on 127.0.0.1 whose local end is ``port`` (the
    listener's side of each accepted link)."""
    lines = Path("/proc/net/tcp").read_text().splitlines()[1:]
    fields = [line.split() for line in lines]
    return sum(1 for f in fields if f[3] == "01" and int(f[1].split(":")[1], 16) == port)


def tcp_listeners_of(pid: int) -> list[int]:
    """The TCP ports process ``pid`` listens on (its sockets in state LISTEN)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    ports = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            f = line.split()
            if f[3] == "0A" and f[9] in inodes:
                ports.append(int(f[1].rsplit(":", 1)[1], 16))
    return ports


def wait_for_run(out: Path, proc) -> dict:
    """run.json, once the launcher has started every child (pids.json is written)."""
    deadline = time.monotonic() + liveness_s(30)
    while not (out / "pids.json").exists():
        assert time.monotonic() < deadline and proc.poll() is None, "the run never started"
        time.sleep(0.05)
    return json.loads((out / "run.json").read_text())


def wait_until(count, expected: int, what: str, seconds: float = 20) -> None:
    """Wait until ``count()`` is ``expected`` (it only grows while the run starts)."""
    deadline = time.monotonic() + liveness_s(seconds)
    while count() != expected:
        assert time.monotonic() < deadline, (what, count(), expected)
        time.sleep(0.1)


def unix_sockets_named(path: str) -> int:
    """Sockets bound to ``path`` (Linux lists the listener and every accepted
    connection under the listener's name)."""
    lines = Path("/proc/net/unix").read_text().splitlines()[1:]
    return sum(1 for line in lines if line.split()[-1] == path)


@pytest.fixture(scope="module")
def paced_runs(tmp_path_factory):
    """The two paced runs below, side by side (``at_once``): they mostly wait."""
    def near(name: str) -> tuple[Path, Path]:
        folder = tmp_path_factory.mktemp(name)
        return config_variant(folder, "exp7", NEAR_GOAL), folder
    return at_once(unix=lambda: unix_socket_run(*near("unix")),
                   tcp=lambda: tcp_run(*near("tcp")))


def test_children_use_the_unix_socket_and_the_router_has_no_tcp_listener(paced_runs):
    """The run's own processes, and this user's others (swarm join, swarm view), reach
    the router on a socket no other user can open: it listens on no TCP port (world's
    own endpoint for the direct links stays TCP, docs/security.md)."""
    paced_runs["unix"].result()


def test_tcp_for_the_children_by_default_and_controllers_linked_to_world(paced_runs):
    paced_runs["tcp"].result()


def unix_socket_run(exp7: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = start_swarm("up", str(exp7), "--rate", "2", "--local-transport", "unix",
                       "--out", str(out))
    try:
        run = wait_for_run(out, proc)
        local = run["local_endpoint"]
        assert run["endpoint"] == local and local.startswith("unixsock-stream/")
        sock = local.removeprefix("unixsock-stream/")
        mode = os.stat(os.path.dirname(sock)).st_mode
        assert stat.S_IMODE(mode) == 0o700  # only this user can reach the socket
        children = len(json.loads((out / "pids.json").read_text())) - 1
        # the listener and one link per child
        wait_until(lambda: unix_sockets_named(sock), 1 + children, "bus.sock")
        # world's own endpoint stays TCP: one link per controller, none from anyone else
        assert run["world_link"].startswith("tcp/127.0.0.1:")
        port = int(run["world_link"].rsplit(":", 1)[1])
        wait_until(lambda: tcp_links_accepted_on(port), EXP7_CONTROLLERS, "links to world")
        assert tcp_listeners_of(proc.pid) == []  # the launcher's router: none
        # another process of this user reaches the same run on the socket, hears the clock
        heard = []
        with open_session("client", connect=[run["endpoint"]]) as session:
            sub = session.declare_subscriber(Keys(run["run_id"]).clock,
                                             lambda sample: heard.append(sample))
            deadline = time.monotonic() + liveness_s(20)
            while not heard:
                assert time.monotonic() < deadline, "no clock on the socket"
                time.sleep(0.05)
            sub.undeclare()
        proc.communicate(timeout=liveness_s(120))
    finally:
        kill_if_running(proc)
    assert proc.returncode == 0
    assert not os.path.exists(os.path.dirname(sock))  # removed with the router
    assert_poses_equal_in_process(out / "run.mcap", exp7)


def tcp_run(exp7: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = start_swarm("up", str(exp7), "--rate", "2", "--out", str(out))
    try:
        run = wait_for_run(out, proc)
        assert run["local_endpoint"] == run["endpoint"]
        world = run["world_link"]
        assert world.startswith("tcp/127.0.0.1:") and world != run["endpoint"]
        port = int(world.rsplit(":", 1)[1])
        wait_until(lambda: tcp_links_accepted_on(port), EXP7_CONTROLLERS, "links to world")
        # every node runs zenoh on two workers (NODE_RUNTIME); the router on zenoh's own.
        # A node's threads start with its session (the planner and the recorder are not
        # waited for above); zenoh's default would have rx threads from then on
        pids = json.loads((out / "pids.json").read_text())
        assert "rx" in zenoh_runtimes(pids.pop("launcher"))
        wait_until(lambda: sum(zenoh_runtimes(pid) == {"app", "tx"} for pid in pids.values()),
                   len(pids), "nodes on two zenoh workers")
        proc.communicate(timeout=liveness_s(120))
    finally:
        kill_if_running(proc)
    assert proc.returncode == 0
    assert_poses_equal_in_process(out / "run.mcap", exp7)


def test_star_topology_puts_everything_through_the_router(tmp_path, exp7):
    out = tmp_path / "run"
    r = run_swarm("up", str(exp7), "--topology", "star", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "run.json").read_text())["world_link"] is None
    assert_poses_equal_in_process(out / "run.mcap", exp7)
