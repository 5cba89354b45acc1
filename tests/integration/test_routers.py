"""A router per host: three network namespaces, each with its own ``swarm router``.

World, planner, leader and the recorder live on the first host; f1 and f2 on the
second, f3 and f4 on the third; every process talks only to its own host's router
(on that host's loopback), and the second and third routers link to the first
over their own veth pairs. The run equals the in-process run bit for bit.
"""

from __future__ import annotations

import os
import random
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.integration.helpers import (
    NEAR_GOAL,
    ROOT,
    assert_poses_equal_in_process,
    config_variant,
    swarm_env,
    zenoh_runtimes,
    zenoh_runtimes_once_sending,
)
from tests.integration.test_multihost import sh
from tests.tiers import liveness_s

LOCAL = "tcp/127.0.0.1:7447"


@pytest.fixture
def three_hosts():
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("network namespaces need root and iproute2")
    tag = f"{os.getpid() % 1000}{random.randrange(100)}"
    hosts = [f"sr{x}{tag}" for x in "abc"]
    nets = [f"10.78.{random.randrange(1, 120)}", f"10.78.{random.randrange(130, 250)}"]
    if sh("ip", "netns", "add", hosts[0]).returncode != 0:
        pytest.skip("cannot make a network namespace")
    try:
        for h in hosts[1:]:
            sh("ip", "netns", "add", h)
        for k, (h, net) in enumerate(zip(hosts[1:], nets, strict=True)):
            ea, eb = f"r{k}a{tag}", f"r{k}b{tag}"
            for step in (("ip", "link", "add", ea, "type", "veth", "peer", "name", eb),
                         ("ip", "link", "set", ea, "netns", hosts[0]),
                         ("ip", "link", "set", eb, "netns", h),
                         ("ip", "-n", hosts[0], "addr", "add", f"{net}.1/24", "dev", ea),
                         ("ip", "-n", h, "addr", "add", f"{net}.2/24", "dev", eb),
                         ("ip", "-n", hosts[0], "link", "set", ea, "up"),
                         ("ip", "-n", h, "link", "set", eb, "up")):
                r = sh(*step)
                if r.returncode != 0:
                    pytest.skip(f"{' '.join(step)}: {r.stderr.strip()}")
        for h in hosts:
            sh("ip", "-n", h, "link", "set", "lo", "up")
        yield hosts, [f"{net}.1" for net in nets]
    finally:
        for h in hosts:
            sh("ip", "netns", "del", h)


def test_three_hosts_with_a_router_each_equal_the_in_process_run(three_hosts, tmp_path):
    (a, b, c), (to_b, to_c) = three_hosts
    swarm = [sys.executable, "-m", "swarm.cli"]
    cfg, run = str(config_variant(tmp_path, "exp7", NEAR_GOAL)), "exp7-routers"
    procs: list[subprocess.Popen] = []

    def start(host: str, *args: str) -> subprocess.Popen:
        log = open(tmp_path / f"{host}-{len(procs)}.log", "w")  # noqa: SIM115
        p = subprocess.Popen(["ip", "netns", "exec", host, *swarm, *args], cwd=ROOT,
                             stdout=log, stderr=subprocess.STDOUT, env=swarm_env())
        procs.append(p)
        return p

    node = ("node", "--run", run, "--connect", LOCAL)
    try:
        start(a, "router", "-l", LOCAL, "-l", f"tcp/{to_b}:7447", "-l", f"tcp/{to_c}:7447",
              "--insecure")
        start(b, "router", "-l", LOCAL, "-e", f"tcp/{to_b}:7447")
        start(c, "router", "-l", LOCAL, "-e", f"tcp/{to_c}:7447")
        time.sleep(1.0)
        expect = [x for t in ("leader/leader", "follower/f1", "follower/f2", "follower/f3",
                              "follower/f4", "recorder/recorder") for x in ("--expect", t)]
        recorder = start(a, node[0], "recorder", cfg, *node[1:], "--out",
                         str(tmp_path / "run.mcap"))
        start(a, node[0], "planner", cfg, *node[1:])
        world = start(a, node[0], "world", cfg, *node[1:], *expect)
        start(a, node[0], "leader", cfg, *node[1:], "--robot", "leader")
        for host, robots in ((b, ("f1", "f2")), (c, ("f3", "f4"))):
            for robot in robots:
                follower = start(host, node[0], "follower", cfg, *node[1:], "--robot", robot)
        # a swarm node runs zenoh on two workers (NODE_RUNTIME), a swarm router on
        # zenoh's default
        assert zenoh_runtimes_once_sending(follower) == {"app", "tx"}
        assert "rx" in zenoh_runtimes(procs[0].pid)
        assert world.wait(timeout=liveness_s(120)) == 0, (tmp_path / f"{a}-4.log").read_text()
        assert recorder.wait(timeout=liveness_s(30)) == 0
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=liveness_s(10))
            except subprocess.TimeoutExpired:
                p.kill()
    assert_poses_equal_in_process(tmp_path / "run.mcap", Path(cfg), run)
