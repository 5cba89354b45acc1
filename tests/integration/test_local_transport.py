"""With --local-transport unix the processes a launcher starts reach its router over a
private Unix socket, while the run stays reachable over TCP; the pose stream is the
same either way."""

from __future__ import annotations

import json
import os
import stat
import time
from pathlib import Path

from swarm.bus.keys import Keys
from swarm.bus.session import open_session
from tests.conftest import CONFIGS
from tests.integration.helpers import (
    assert_poses_equal_in_process,
    kill_if_running,
    run_swarm,
    start_swarm,
)

EXP7 = CONFIGS / "exp7.toml"


def unix_sockets_named(path: str) -> int:
    """Sockets bound to ``path`` (Linux lists the listener and every accepted
    connection under the listener's name)."""
    lines = Path("/proc/net/unix").read_text().splitlines()[1:]
    return sum(1 for line in lines if line.split()[-1] == path)


def test_children_use_the_unix_socket_and_tcp_stays_open(tmp_path):
    out = tmp_path / "run"
    proc = start_swarm("up", str(EXP7), "--rate", "2", "--local-transport", "unix",
                       "--out", str(out))
    try:
        deadline = time.monotonic() + 30
        while not (out / "pids.json").exists():
            assert time.monotonic() < deadline and proc.poll() is None, "the run never started"
            time.sleep(0.05)
        run = json.loads((out / "run.json").read_text())
        assert run["endpoint"].startswith("tcp/127.0.0.1:")
        local = run["local_endpoint"]
        assert local.startswith("unixsock-stream/")
        sock = local.removeprefix("unixsock-stream/")
        mode = os.stat(os.path.dirname(sock)).st_mode
        assert stat.S_IMODE(mode) == 0o700  # only this user can reach the socket
        children = len(json.loads((out / "pids.json").read_text())) - 1
        deadline = time.monotonic() + 20
        while unix_sockets_named(sock) < 1 + children:  # the listener and one per child
            assert time.monotonic() < deadline, (unix_sockets_named(sock), children)
            time.sleep(0.1)
        # another process reaches the same run over TCP and hears world's clock
        heard = []
        with open_session("client", connect=[run["endpoint"]]) as session:
            sub = session.declare_subscriber(Keys(run["run_id"]).clock,
                                             lambda sample: heard.append(sample))
            deadline = time.monotonic() + 20
            while not heard:
                assert time.monotonic() < deadline, "no clock over TCP"
                time.sleep(0.05)
            sub.undeclare()
        proc.communicate(timeout=120)
    finally:
        kill_if_running(proc)
    assert proc.returncode == 0
    assert not os.path.exists(os.path.dirname(sock))  # removed with the router
    assert_poses_equal_in_process(out / "run.mcap", EXP7)


def test_tcp_for_the_children_by_default(tmp_path):
    out = tmp_path / "run"
    r = run_swarm("up", str(EXP7), "--out", str(out))
    assert r.returncode == 0, r.stderr
    run = json.loads((out / "run.json").read_text())
    assert run["local_endpoint"] == run["endpoint"]
    assert_poses_equal_in_process(out / "run.mcap", EXP7)
