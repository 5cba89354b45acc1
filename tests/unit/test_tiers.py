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


def has_marker(names: set[str]):
    """The matcher ``-m`` gives an expression: whether a test has marker ``name``."""
    return lambda name, /, **_kwargs: name in names


def test_ci_selections_put_each_test_in_one_tier(request):
    """.ci/run's two selections, evaluated as pytest's ``-m`` evaluates them on every
    test this session collected (the whole suite in a whole run): each test in exactly
    one, the fast tier's tests alone in the first (it runs first and stops CI if it
    fails), the integration and containers tiers' in the second; the containers tier
    with its own timeout. (It collected the suite in subprocesses, a minute of the
    suite's time.)"""
    from _pytest.mark.expression import Expression

    ci = (ROOT / ".ci" / "run").read_text()
    exprs = re.findall(r'^tier \S+ "([^"]+)"', ci, flags=re.M)
    assert len(exprs) == 2, exprs
    selections = [Expression.compile(e) for e in exprs]
    for item in request.session.items:
        marked = has_marker({m.name for m in item.iter_markers()})
        chosen = [i for i, sel in enumerate(selections) if sel.evaluate(marked)]
        assert len(chosen) == 1, (item.nodeid, [exprs[i] for i in chosen])
        assert (chosen[0] == 0) == (tier_of(item) == "fast"), (item.nodeid, exprs[chosen[0]])
    assert TIMEOUT_S["containers"] >= TIMEOUT_S["integration"]


def test_the_selection_check_sees_a_test_in_two_tiers():
    from _pytest.mark.expression import Expression

    both = [Expression.compile("not containers"), Expression.compile("integration")]
    assert sum(sel.evaluate(has_marker({"integration"})) for sel in both) == 2


def test_markers_are_strict(pytestconfig):
    assert pytestconfig.getini("addopts") and "--strict-markers" in pytestconfig.getini(
        "addopts")
