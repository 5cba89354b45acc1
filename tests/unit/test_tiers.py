"""The suite's tiers hold (tests/tiers.py): the fast tier cannot reach outside the
process, every integration and containers test is marked, every test has a timeout."""

from __future__ import annotations

import re
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import zenoh

from tests.tiers import (
    CONTAINERS_DIR,
    INTEGRATION_DIR,
    TIMEOUT_S,
    OutsideTheFastTier,
    forbid_the_outside,
    liveness_s,
    tier_of,
)

ROOT = Path(__file__).resolve().parents[2]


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
        if CONTAINERS_DIR in Path(str(item.path)).parents:
            assert tier_of(item) == "containers", item.nodeid
        assert item.get_closest_marker("timeout") is not None, item.nodeid


@pytest.mark.integration
def test_ci_selections_put_each_test_in_one_tier():
    """.ci/run's three selections: the containers tests only in the last one, with the
    containers tier's timeout; the three together are the whole suite once."""
    ci = (ROOT / ".ci" / "run").read_text()
    exprs = re.findall(r'^tier \w+ "([^"]+)"', ci, flags=re.M)
    assert len(exprs) == 3, exprs

    def collect(expr: str) -> tuple[list[str], int]:
        """The tests ``-m expr`` selects, and how many there are in all (pytest's
        ``selected/collected tests collected``: no collection of its own for the whole)."""
        out = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q",
                              "-p", "no:cacheprovider", "-m", expr], cwd=ROOT,
                             capture_output=True, text=True, timeout=liveness_s(120))
        counts = re.search(r"^(\d+)/(\d+) tests collected", out.stdout, flags=re.M)
        assert counts, out.stdout[-500:] + out.stderr[-500:]
        selected = [line for line in out.stdout.splitlines() if "::" in line]
        assert len(selected) == int(counts[1]), (expr, counts[0])
        return selected, int(counts[2])

    (fast, n_fast), (integration, n_integration), (containers, n_containers) = (
        collect(e) for e in exprs)
    every = fast + integration + containers
    assert n_fast == n_integration == n_containers, (n_fast, n_integration, n_containers)
    assert len(every) == len(set(every)) == n_fast, "a test in two tiers or none"
    assert containers and all(t.startswith("tests/containers/") for t in containers)
    assert not [t for t in fast + integration if t.startswith("tests/containers/")]
    assert TIMEOUT_S["containers"] >= TIMEOUT_S["integration"]


def test_markers_are_strict(pytestconfig):
    assert pytestconfig.getini("addopts") and "--strict-markers" in pytestconfig.getini(
        "addopts")
