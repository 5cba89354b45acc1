"""Which node links where: with world's endpoint for direct links, world and the
controllers are peers, everyone else a client of the router; without it, all clients.
The ports the launcher picks stay its own until the run ends."""

from __future__ import annotations

import errno
import socket
import time
from pathlib import Path

import pytest

from swarm.bus.session import open_session
from swarm.runner.options import UpOptions
from swarm.runner.router import open_router
from swarm.runner.supervisor import Swarm
from tests.tiers import liveness_s

ROUTER = "tcp/127.0.0.1:7447"
WORLD = "tcp/127.0.0.1:7450"


@pytest.fixture
def spawned(tmp_path, monkeypatch):
    def start(world_link, low_latency=False):
        swarm = Swarm("r", ROUTER, Path("c.toml"), tmp_path, 1, None, world_link=world_link,
                      low_latency=low_latency)
        got = {}
        monkeypatch.setattr(swarm, "spawn", lambda name, opts: got.__setitem__(name, opts))
        swarm.start_all(["leader", "f1", "f2"], True)
        return got
    return start


def test_direct_links_make_world_and_the_controllers_peers(spawned):
    got = spawned(WORLD)
    world = got["world"]
    assert (world.mode, world.listen, world.connect) == ("peer", (WORLD,), (ROUTER,))
    for robot in ("leader", "f1", "f2"):
        opts = got[robot]
        assert (opts.mode, opts.listen, opts.connect) == ("peer", (), (ROUTER, WORLD))
    for name in ("recorder", "planner"):
        assert (got[name].mode, got[name].connect) == ("client", (ROUTER,))
    assert got["world"].expect  # the options of the role are kept
    assert got["recorder"].out is not None


def test_low_latency_links_are_asked_for_by_world_and_the_controllers_only(spawned):
    """A link is low-latency only if both ends ask (docs/protocol.md): the router,
    recorder and planner keep zenoh's default, so the plan and ``event/done`` never
    cross such a link."""
    got = spawned(WORLD, low_latency=True)
    assert {name for name, opts in got.items() if opts.low_latency} == \
        {"world", "leader", "f1", "f2"}
    assert not any(opts.low_latency for opts in spawned(WORLD).values())


def test_without_direct_links_everyone_is_a_client_of_the_router(spawned):
    for name, opts in spawned(None).items():
        assert (opts.mode, opts.listen, opts.connect) == ("client", (), (ROUTER,)), name


def _port_of(endpoint: str) -> int:
    return int(endpoint.rsplit(":", 1)[1])


def _bind_fails(port: int) -> bool:
    with socket.socket() as other:
        try:
            other.bind(("127.0.0.1", port))
        except OSError as exc:
            assert exc.errno == errno.EADDRINUSE
            return True
        return False


def _bind_succeeds_soon(port: int) -> bool:
    """Free again once zenoh's listener, closed, has let go (it may take a moment)."""
    deadline = time.monotonic() + liveness_s(10)
    while _bind_fails(port):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


@pytest.mark.integration
@pytest.mark.parametrize("local_transport", ["tcp", "unix"])
def test_the_launcher_holds_the_ports_it_picked_until_the_run_ends(local_transport):
    """World binds its endpoint only once forked, long after the launcher picked it:
    until then no other process may take the port (nor the router's), and after the
    run both are free again. With the Unix socket the router has no TCP port at all
    (docs/security.md: another user can open no socket of the run's)."""
    bus = open_router(UpOptions("c.toml", local_transport=local_transport), ctx=None)
    try:
        assert bus.world_link is not None
        world = _port_of(bus.world_link)
        if local_transport == "unix":
            assert bus.endpoint == bus.local and bus.endpoint.startswith("unixsock-stream/")
            ports = [world]
        else:
            ports = [world, _port_of(bus.endpoint)]
        assert all(_bind_fails(port) for port in ports)  # the router's: on the reservation
        with open_session("peer", listen=[bus.world_link]):
            socket.create_connection(("127.0.0.1", world), timeout=5).close()
    finally:
        bus.close()
    assert all(_bind_succeeds_soon(port) for port in ports)
