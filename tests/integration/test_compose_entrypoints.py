"""docker-compose.yml's services, run as local processes against a router on 127.0.0.1.

No Docker engine is needed: every service's command is `swarm node ...`, the
entry point a container would run, with the router's address swapped for a
local one. The run must complete and leave a valid log.
"""

from __future__ import annotations

import subprocess
import sys

import yaml
from mcap.reader import make_reader

from swarm.bus.session import free_tcp_port, open_session
from tests.integration.helpers import ROOT
from tests.tiers import liveness_s


def test_compose_services_run_exp7_with_the_same_entry_points(tmp_path):
    compose = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    services = compose["services"]
    assert services["router"]["image"].startswith("eclipse/zenoh")
    nodes = {name: svc["command"] for name, svc in services.items() if name != "router"}
    assert {c[1] for c in nodes.values()} == {"world", "planner", "leader", "follower",
                                              "recorder"}
    port = free_tcp_port()
    router = open_session("router", listen=[f"tcp/127.0.0.1:{port}"])
    procs = {}
    try:
        for name, cmd in nodes.items():
            args = [a.replace("tcp/router:7447", f"tcp/127.0.0.1:{port}")
                     .replace("/runs/", f"{tmp_path}/") for a in cmd]
            procs[name] = subprocess.Popen([sys.executable, "-m", "swarm.cli", *args],
                                           cwd=ROOT, stdout=subprocess.PIPE,
                                           stderr=subprocess.STDOUT, text=True)
        outputs = {name: p.communicate(timeout=liveness_s(120))[0] for name, p in procs.items()}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
        router.close()
    assert {n: p.returncode for n, p in procs.items()} == {n: 0 for n in procs}, outputs
    with open(tmp_path / "exp7.mcap", "rb") as fh:
        reader = make_reader(fh)
        done = [m for _s, c, m in reader.iter_messages() if c.topic == "swarm/exp7/event/done"]
    assert len(done) == 1
    import msgpack
    assert msgpack.unpackb(done[0].data)["completed"] is True
