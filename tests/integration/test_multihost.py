"""Two hosts: a swarm in one network namespace, a follower joining from another.

The namespaces are this test's own (``ip netns``, a veth pair, a private /24
that exists only between them). Skipped where namespaces cannot be made
(not root, no iproute2).
"""

from __future__ import annotations

import os
import random
import shutil
import subprocess
import sys

import pytest

from tests.integration.helpers import JOINER_WALL_S, ROOT, load_result
from tests.integration.test_resilience import TWO_FOLLOWERS_NEAR, finish, wait_for_ticks
from tests.tiers import liveness_s


def sh(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(args, capture_output=True, text=True)


@pytest.fixture
def two_hosts():
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("network namespaces need root and iproute2")
    tag = f"{os.getpid() % 10000}{random.randrange(100)}"
    a, b = f"swa{tag}", f"swb{tag}"
    net = f"10.77.{random.randrange(1, 250)}"
    made = sh("ip", "netns", "add", a)
    if made.returncode != 0:
        pytest.skip(f"cannot make a network namespace: {made.stderr.strip()}")
    try:
        sh("ip", "netns", "add", b)
        steps = [
            ("ip", "link", "add", f"va{tag}", "type", "veth", "peer", "name", f"vb{tag}"),
            ("ip", "link", "set", f"va{tag}", "netns", a),
            ("ip", "link", "set", f"vb{tag}", "netns", b),
            ("ip", "-n", a, "addr", "add", f"{net}.1/24", "dev", f"va{tag}"),
            ("ip", "-n", b, "addr", "add", f"{net}.2/24", "dev", f"vb{tag}"),
            ("ip", "-n", a, "link", "set", f"va{tag}", "up"),
            ("ip", "-n", b, "link", "set", f"vb{tag}", "up"),
            ("ip", "-n", a, "link", "set", "lo", "up"),
            ("ip", "-n", b, "link", "set", "lo", "up"),
        ]
        for step in steps:
            r = sh(*step)
            if r.returncode != 0:
                pytest.skip(f"{' '.join(step)}: {r.stderr.strip()}")
        yield a, b, f"{net}.1"
    finally:
        sh("ip", "netns", "del", a)
        sh("ip", "netns", "del", b)


def test_a_follower_on_another_host_joins_over_the_network(two_hosts, tmp_path):
    host_a, host_b, address = two_hosts
    cfg = tmp_path / "two.toml"
    cfg.write_text(TWO_FOLLOWERS_NEAR)
    run_dir = tmp_path / "run"
    swarm = [sys.executable, "-m", "swarm.cli"]
    # the two converge near t = 19 s: kept open JOINER_WALL_S of wall time (at --rate 4)
    # for the join
    up = subprocess.Popen(["ip", "netns", "exec", host_a, *swarm, "up", str(cfg), "--rate", "4",
                           "--wait-for-joins", f"{4 * liveness_s(JOINER_WALL_S):g}",
                           "--secure", "--listen",
                           f"tls/{address}:7447", "--out", str(run_dir)],
                          cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_ticks(run_dir)
    join = subprocess.run(["ip", "netns", "exec", host_b, *swarm, "join", str(run_dir),
                           "--start", "0.5,2.5,0", "--d", "2.0", "--phi", "0.0"],
                          cwd=ROOT, capture_output=True, text=True, timeout=liveness_s(120))
    code, out = finish(up)
    assert join.returncode == 0, join.stdout + join.stderr
    assert "joined as j1" in join.stdout  # the run's first spare identity
    assert code == 0, out
    result = load_result(run_dir)
    assert result["endpoint"] == f"tls/{address}:7447"  # secure across the hosts
    j1 = next(r for r in result["robots"] if r["id"] == "j1")
    assert j1["distance_error_m"] <= 0.02 and j1["angle_error_rad"] <= 0.02
