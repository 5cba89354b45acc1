"""The suite's tiers hold (tests/tiers.py): the fast tier cannot reach outside the
process, every integration test is marked, every test has a timeout."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

import pytest
import zenoh

from tests.tiers import INTEGRATION_DIR, OutsideTheFastTier, forbid_the_outside


def test_a_fast_test_cannot_start_a_process_open_a_socket_or_a_session():
    with pytest.MonkeyPatch.context() as patch:
        forbid_the_outside(patch)
        with pytest.raises(OutsideTheFastTier, match="started a process"):
            subprocess.run([sys.executable, "-c", "pass"], check=False)
        with socket.socket() as s, pytest.raises(OutsideTheFastTier, match=r"socket\.bind"):
            s.bind(("127.0.0.1", 0))
        with socket.socket() as s, pytest.raises(OutsideTheFastTier, match=r"socket\.connect"):
            s.connect(("127.0.0.1", 9))
        with pytest.raises(OutsideTheFastTier, match="zenoh session"):
            zenoh.open(zenoh.Config())
        a, b = socket.socketpair()  # a local pair (asyncio's self-pipe) is no network
        a.close()
        b.close()


def test_this_test_runs_under_the_guard():
    """The guard is on for fast tests (a test that cannot fail is a defect: the one
    above checks the guard itself, this one that it is applied)."""
    with pytest.raises(OutsideTheFastTier):
        subprocess.run(["true"], check=False)


def test_every_collected_test_has_its_tier_and_a_timeout(request):
    items = request.session.items
    assert items
    for item in items:
        under_integration = INTEGRATION_DIR in Path(str(item.path)).parents
        if under_integration:
            assert item.get_closest_marker("integration") is not None, item.nodeid
        assert item.get_closest_marker("timeout") is not None, item.nodeid


def test_markers_are_strict(pytestconfig):
    assert pytestconfig.getini("addopts") and "--strict-markers" in pytestconfig.getini(
        "addopts")
