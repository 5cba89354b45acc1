"""The zenoh session every process opens: shared memory stays off; peers link only
where they are told."""

from __future__ import annotations

import errno
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh

from swarm.bus.session import (
    LOW_LATENCY_MESSAGE_MAX,
    NODE_RUNTIME,
    ReservedPort,
    free_tcp_port,
    low_latency_refusal,
    make_config,
    open_session,
    publisher,
    use_node_runtime,
    zenoh_runtime_refusal,
)
from tests.integration.helpers import ZENOH_RUNTIMES
from tests.tiers import liveness_s

BLOCK = zenoh.CongestionControl.BLOCK

ROOT = Path(__file__).resolve().parents[2]

#: Run in a fresh process, so that no other test's sessions count: a router and two
#: clients of open_session, 20 puts of 8 KB from one client to the other; prints
#: what arrived and the names of the process's threads.
PROBE = """
import json, os, time
import pytest
import zenoh
import pytest

from swarm.bus.session import free_tcp_port, make_config, open_session
from tests.tiers import liveness_s
endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
got = []
with open_session("router", listen=[endpoint]), \\
        open_session("client", connect=[endpoint]) as a, \\
        open_session("client", connect=[endpoint]) as b:
    sub = b.declare_subscriber("test/shm", lambda s: got.append(s.payload.to_bytes()))
    time.sleep(0.5)
    payload = os.urandom(8 * 1024)
    for _ in range(20):  # zenoh sets its pool up lazily, after a first large put
        a.put("test/shm", payload, congestion_control=zenoh.CongestionControl.BLOCK)
        time.sleep(0.05)
    deadline = time.monotonic() + liveness_s(10)
    while len(got) < 20 and time.monotonic() < deadline:
        time.sleep(0.05)
    names = [open(f"/proc/self/task/{t}/comm").read().strip()
             for t in os.listdir("/proc/self/task")]
    sub.undeclare()
print(json.dumps({"intact": got == [payload] * 20, "threads": names}))
"""


@pytest.mark.integration
def test_a_large_put_goes_over_the_link_not_zenohs_shared_memory():
    """zenoh 1.x puts a payload of ≥ 3 KB (a clock of 128 followers) into a shared pool
    and starts watchdog threads for it; with SHARED_MEMORY off neither happens (the
    lockstep at 128 followers was 12–16 % faster without it). Checked to fail with
    SHARED_MEMORY on."""
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                         cwd=ROOT, timeout=liveness_s(60), check=True)
    probe = json.loads(out.stdout.strip().splitlines()[-1])
    assert probe["intact"]
    assert not [name for name in probe["threads"] if name.startswith("Watchdog")]


@pytest.mark.integration
def test_a_process_on_the_node_runtime_runs_zenoh_on_two_workers_and_delivers(monkeypatch):
    """NODE_RUNTIME is RON that this zenoh takes (a typo makes zenoh panic): a router and
    two clients in one process pass every message, and zenoh has threads of two
    runtimes only, ``app`` and ``tx`` (its default: app, acc, rx, tx and net)."""
    monkeypatch.setenv("ZENOH_RUNTIME", NODE_RUNTIME)
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                         cwd=ROOT, timeout=liveness_s(60), check=True)
    probe = json.loads(out.stdout.strip().splitlines()[-1])
    assert probe["intact"]
    runtimes = {name.split("-")[0] for name in probe["threads"]} & set(ZENOH_RUNTIMES)
    assert runtimes == {"app", "tx"}


def test_the_node_runtime_gives_way_to_the_users_own(monkeypatch):
    monkeypatch.setenv("ZENOH_RUNTIME", "(rx: (worker_threads: 3))")
    use_node_runtime()
    assert os.environ["ZENOH_RUNTIME"] == "(rx: (worker_threads: 3))"
    monkeypatch.delenv("ZENOH_RUNTIME")
    use_node_runtime()
    assert os.environ["ZENOH_RUNTIME"] == NODE_RUNTIME
    monkeypatch.setenv("ZENOH_RUNTIME", " ")  # as unset: zenoh would panic on it
    use_node_runtime()
    assert os.environ["ZENOH_RUNTIME"] == NODE_RUNTIME


@pytest.mark.integration
@pytest.mark.parametrize(("value", "reason"), [
    ("garbage", "'garbage': ExpectedDifferentStructName"),
    ("(app: (worker_threads: x))", "ExpectedInteger at line 1, column 23"),
    ("(app: (worker_threads: 0))", "'(app: (worker_threads: 0))': Worker threads cannot be "
                                   "set to 0 (zenoh's RON"),
])
def test_a_zenoh_runtime_zenoh_cannot_read_is_refused_in_one_line(value, reason,
                                                                  monkeypatch):
    monkeypatch.setenv("ZENOH_RUNTIME", value)
    refusal = zenoh_runtime_refusal()
    assert refusal is not None and refusal.startswith("ZENOH_RUNTIME: zenoh cannot use ")
    assert reason in refusal and "\n" not in refusal and " at /" not in refusal


@pytest.mark.integration
def test_a_zenoh_runtime_zenoh_reads_or_none_at_all_is_taken(monkeypatch):
    monkeypatch.setenv("ZENOH_RUNTIME", NODE_RUNTIME)
    assert zenoh_runtime_refusal() is None
    monkeypatch.setenv("ZENOH_RUNTIME", "")
    assert zenoh_runtime_refusal() is None and "ZENOH_RUNTIME" not in os.environ
    assert zenoh_runtime_refusal() is None


@pytest.mark.integration
@pytest.mark.parametrize("command", [
    ["-m", "swarm.cli"],
    ["-c", "from swarm.command import main; main()"],  # the console script: its forkserver
], ids=["module", "console-script"])                   # starts before the check
def test_swarm_up_refuses_a_bad_zenoh_runtime_before_it_makes_anything(command, tmp_path):
    out, tmp = tmp_path / "run", tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "ZENOH_RUNTIME": "garbage", "TMPDIR": str(tmp)}
    proc = subprocess.run([sys.executable, *command, "up", str(ROOT / "configs" / "exp7.toml"),
                           "--out", str(out)],
                          capture_output=True, text=True, env=env, cwd=ROOT,
                          timeout=liveness_s(120))
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("swarm: error: ZENOH_RUNTIME: zenoh cannot use 'garbage'")
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert not out.exists()
    assert list(tmp.iterdir()) == []  # no pymp-* folder of the forkserver left


@pytest.mark.integration
def test_peers_link_only_to_the_endpoints_given_and_deliver_once():
    """The direct links of ``--topology direct``: world a peer listening on its own
    endpoint, two controllers peers that connect to the router and to world (one of
    them opened before world listens). A controller links to world but not to the
    other controller (gossip on, they mesh: checked), and every message arrives once
    and in order, directly and at a client of the router alike."""
    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    world_ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    n = 50
    # c1 opens before world listens: it links to world once world is up
    with open_session("router", listen=[router]), \
            open_session("peer", connect=[router, world_ep]) as c1, \
            open_session("peer", listen=[world_ep], connect=[router]) as world, \
            open_session("peer", connect=[router, world_ep]) as c2, \
            open_session("client", connect=[router]) as logger:
        got: dict[str, list[bytes]] = {"c1": [], "world": [], "logger": []}
        subs = [c1.declare_subscriber("t/clock", lambda s: got["c1"].append(s.payload.to_bytes())),
                world.declare_subscriber("t/cmd/*",
                                         lambda s: got["world"].append(s.payload.to_bytes())),
                logger.declare_subscriber("t/**",
                                          lambda s: got["logger"].append(s.payload.to_bytes()))]
        world_id = str(world.info.zid())
        deadline = time.monotonic() + liveness_s(10)
        while world_id not in map(str, c1.info.peers_zid()):
            assert time.monotonic() < deadline, "the controller never linked to world"
            time.sleep(0.02)
        time.sleep(1.0)  # time for a mesh to form, if anything would make one
        assert [str(z) for z in c1.info.peers_zid()] == [world_id]
        assert sorted(map(str, world.info.peers_zid())) == sorted(
            [str(c1.info.zid()), str(c2.info.zid())])
        clock = world.declare_publisher("t/clock", congestion_control=BLOCK)
        cmd = c1.declare_publisher("t/cmd/c1", congestion_control=BLOCK)
        for k in range(n):
            clock.put(b"clock %d" % k)
            cmd.put(b"cmd %d" % k)
        deadline = time.monotonic() + liveness_s(10)
        while min(len(got["c1"]), len(got["world"]), len(got["logger"]) // 2) < n:
            assert time.monotonic() < deadline, {k: len(v) for k, v in got.items()}
            time.sleep(0.02)
        time.sleep(0.3)  # a duplicate would arrive now
        for sub in subs:
            sub.undeclare()
    assert got["c1"] == [b"clock %d" % k for k in range(n)]
    assert got["world"] == [b"cmd %d" % k for k in range(n)]
    assert sorted(got["logger"]) == sorted(got["c1"] + got["world"])


def test_a_peer_listens_only_where_told_and_gossips_with_nobody():
    """zenoh's own peer listens on ``tcp/[::]:0`` (every interface) and gossips."""
    conf = make_config("peer", connect=["tcp/127.0.0.1:7447"])
    assert json.loads(conf.get_json("listen/endpoints")) == []
    assert json.loads(conf.get_json("scouting/gossip/enabled")) is False
    conf = make_config("peer", listen=["tcp/127.0.0.1:7450"])
    assert json.loads(conf.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7450"]


@pytest.mark.integration
def test_a_reserved_port_is_kept_from_others_but_left_to_zenoh():
    """Held, the port is refused to a plain bind (and never handed out by the OS)
    while a zenoh listener may take it; closed, it is free once zenoh is gone."""
    with ReservedPort() as port:
        with socket.socket() as other, pytest.raises(OSError) as refused:
            other.bind(("127.0.0.1", port.port))
        assert refused.value.errno == errno.EADDRINUSE
        with open_session("peer", listen=[port.endpoint()]):
            socket.create_connection(("127.0.0.1", port.port), timeout=5).close()
    # zenoh's closed listener may let go a moment later
    deadline = time.monotonic() + liveness_s(10)
    while True:
        with socket.socket() as other:
            try:
                other.bind(("127.0.0.1", port.port))
                break
            except OSError:
                assert time.monotonic() < deadline, "the port was never free again"
        time.sleep(0.05)


def test_low_latency_is_asked_for_only_when_wanted():
    conf = make_config("peer", connect=["tcp/127.0.0.1:7447"], low_latency=True)
    assert json.loads(conf.get_json("transport/unicast/lowlatency")) is True
    assert json.loads(conf.get_json("transport/unicast/qos/enabled")) is False  # zenoh's rule
    for mode in ("peer", "client", "router"):
        assert json.loads(make_config(mode).get_json("transport/unicast/lowlatency")) is False


def _linked(a: zenoh.Session, b: zenoh.Session) -> None:
    deadline = time.monotonic() + liveness_s(10)
    while str(b.info.zid()) not in map(str, a.info.peers_zid()):
        assert time.monotonic() < deadline, "the peers never linked"
        time.sleep(0.02)


def _heard(put: object, sink: list[bytes]) -> None:
    """Put (``put()``) until ``sink`` has heard one, then forget what it heard: the
    subscription is known where the puts start."""
    deadline = time.monotonic() + liveness_s(10)
    while not sink:
        assert time.monotonic() < deadline, "the subscription never reached the publisher"
        put()  # type: ignore[operator]
        time.sleep(0.05)
    time.sleep(0.1)  # probes still on their way
    sink.clear()


def _received(sink: list[bytes], count: int, wait_s: float = 10.0) -> list[bytes]:
    deadline = time.monotonic() + liveness_s(wait_s)
    while len(sink) < count and time.monotonic() < deadline:
        time.sleep(0.02)
    return sink


@pytest.mark.integration
def test_a_low_latency_link_carries_the_largest_clock_and_the_router_link_anything():
    """The direct link of world and a controller, both asking for low latency, carries
    a payload of LOW_LATENCY_MESSAGE_MAX bytes and the next one; world's put of 200 kB
    (the done event of a large run) reaches a client of the router over world's
    default link to it. And the direct link is a low-latency one: a payload of 100 kB,
    which zenoh's default link would cut into fragments, never comes over it (zenoh
    1.10: it broke the link). Checked to fail with the budget at 64 KiB."""
    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    world_ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    with open_session("router", listen=[router]), \
            open_session("peer", listen=[world_ep], connect=[router], low_latency=True) as world, \
            open_session("peer", connect=[router, world_ep], low_latency=True) as ctrl, \
            open_session("client", connect=[router]) as logger:
        _linked(ctrl, world)
        at_ctrl: list[bytes] = []
        at_logger: list[bytes] = []
        subs = [ctrl.declare_subscriber("t/clock", lambda s: at_ctrl.append(s.payload.to_bytes())),
                logger.declare_subscriber("t/done",
                                          lambda s: at_logger.append(s.payload.to_bytes()))]
        clock = publisher(world, "t/clock")
        _heard(lambda: clock.put(b"probe"), at_ctrl)  # world knows of both subscriptions
        _heard(lambda: world.put("t/done", b"probe"), at_logger)
        largest, done = os.urandom(LOW_LATENCY_MESSAGE_MAX), os.urandom(200_000)
        clock.put(largest)
        clock.put(b"next")
        world.put("t/done", done, congestion_control=BLOCK)
        assert _received(at_ctrl, 2) == [largest, b"next"]
        assert _received(at_logger, 1) == [done]
        clock.put(os.urandom(100_000))
        assert _received(at_ctrl, 3, wait_s=1.0) == [largest, b"next"]
        for sub in subs:
            sub.undeclare()


def test_a_tick_of_200_robots_fits_a_low_latency_link_and_of_400_not():
    def robots(n: int) -> list[str]:
        return ["leader", *(f"f{i}" for i in range(1, n))]
    assert low_latency_refusal(robots(200)) is None
    refusal = low_latency_refusal(robots(400))
    assert refusal is not None and "400 robots" in refusal and "--topology star" in refusal


@pytest.mark.integration
def test_a_publisher_waits_for_a_subscriber_that_comes_and_not_for_one_that_does_not():
    """The wait of a controller whose run records (``wait_for_subscriber``): a put
    before the recorder's subscription reached the controller's session was dropped
    (a fork's first snapshot of f4, once in a loaded suite). It returns once a client
    of the router subscribes, and gives up, saying so, when nobody does."""
    import threading

    from swarm.bus.session import publisher, wait_for_subscriber
    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    with open_session("router", listen=[router]), \
            open_session("peer", connect=[router]) as controller, \
            open_session("client", connect=[router]) as recorder:
        alone = publisher(controller, "t/state/nobody")
        assert wait_for_subscriber(alone, timeout_s=0.3) is False
        pub = publisher(controller, "t/state/f1")
        got: list[bytes] = []
        later = threading.Timer(0.2, lambda: subs.append(recorder.declare_subscriber(
            "t/state/*", lambda s: got.append(s.payload.to_bytes()))))
        subs: list = []
        later.start()
        assert wait_for_subscriber(pub, timeout_s=liveness_s(10)) is True
        pub.put(b"first")
        deadline = time.monotonic() + liveness_s(5)
        while not got and time.monotonic() < deadline:
            time.sleep(0.01)
        later.join()
        assert got == [b"first"]
