"""The forkserver of swarm up's nodes: started before anything else only for a
distributed ``swarm up``."""

from __future__ import annotations

import pytest

from swarm.run.nodeserver import wanted


@pytest.mark.parametrize(("argv", "expected"), [
    (["up", "c.toml"], True),
    (["up", "c.toml", "--rate", "2"], True),
    (["up", "c.toml", "--in-process"], False),
    (["up", "--in-proc", "c.toml"], False),
    (["up", "c.toml", "--insecure"], True),
    (["log", "info", "run.mcap"], False),
    ([], False),
])
def test_the_forkserver_is_started_early_only_for_a_distributed_up(argv, expected):
    assert wanted(argv) is expected
