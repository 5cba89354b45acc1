"""Which node links where: with world's endpoint for direct links, world and the
controllers are peers, everyone else a client of the router; without it, all clients."""

from __future__ import annotations

from pathlib import Path

import pytest

from swarm.run.supervisor import Swarm

ROUTER = "tcp/127.0.0.1:7447"
WORLD = "tcp/127.0.0.1:7450"


@pytest.fixture
def spawned(tmp_path, monkeypatch):
    def start(world_link):
        swarm = Swarm("r", ROUTER, Path("c.toml"), tmp_path, 1, None, world_link=world_link)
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


def test_without_direct_links_everyone_is_a_client_of_the_router(spawned):
    for name, opts in spawned(None).items():
        assert (opts.mode, opts.listen, opts.connect) == ("client", (), (ROUTER,)), name
