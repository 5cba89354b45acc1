"""The suite's three tiers, and the one factor its liveness deadlines are scaled by.

- The **fast tier** (``python -m pytest -m "not integration and not containers"``):
  algorithms, codecs,
  config, the model, in-process runs. No real processes, no network, no external
  tools: :func:`forbid_the_outside` makes a fast test that starts a process, opens a
  zenoh session or an IP socket fail, naming what it did, so the tier stays what it
  says.
- The **integration tier** (``-m integration``): every test under
  ``tests/integration/`` (marked by folder, :func:`mark_by_folder`) and every test
  elsewhere marked ``@pytest.mark.integration``: real processes on a real zenoh bus
  on 127.0.0.1, external tools (mypy, check-jsonschema).
- The **containers tier** (``-m containers``): every test under ``tests/containers/``,
  the compose files run for real under podman, the image built offline. It skips,
  with the reason, where podman cannot run (``tests/containers/podman.py``).

Wall-clock waits inside tests are deadlines for liveness only ("it has happened by
now, or it never will"), never measurements. :func:`liveness_s` scales them by
``SWARM_TEST_SLOWDOWN`` (default 1): a machine loaded beyond what the suite was
written for raises the factor instead of a test's number.
"""

from __future__ import annotations

import os
import socket
import subprocess
from pathlib import Path

import pytest

#: How much slower than an idle 2-core machine the suite may find this one.
SLOWDOWN = float(os.environ.get("SWARM_TEST_SLOWDOWN", "1") or "1")
if not SLOWDOWN >= 1.0:
    raise pytest.UsageError(f"SWARM_TEST_SLOWDOWN: must be a number >= 1 (got {SLOWDOWN})")

#: pytest-timeout's limit for one test of each tier (s, before the slowdown): a hang
#: fails with the test's name instead of eating the CI's time.
TIMEOUT_S = {"fast": 60.0, "integration": 300.0, "containers": 1200.0}

INTEGRATION_DIR = Path(__file__).resolve().parent / "integration"
CONTAINERS_DIR = Path(__file__).resolve().parent / "containers"
#: The tiers that a folder gives its tests; the rest are fast unless marked.
TIER_DIRS = {"integration": INTEGRATION_DIR, "containers": CONTAINERS_DIR}


def liveness_s(seconds: float) -> float:
    """A liveness deadline of ``seconds`` on an idle machine, scaled for this one."""
    return seconds * SLOWDOWN


def tier_of(item: pytest.Item) -> str:
    """The tier of a collected test, by its markers: containers, integration or fast."""
    for tier in ("containers", "integration"):
        if item.get_closest_marker(tier) is not None:
            return tier
    return "fast"


def mark_by_folder(items: list[pytest.Item]) -> None:
    """Every test under tests/integration/ (tests/containers/) is of the integration
    (containers) tier; every test gets its tier's timeout unless it sets one of its own."""
    for item in items:
        parents = Path(str(item.path)).parents
        for tier, folder in TIER_DIRS.items():
            if folder in parents:
                item.add_marker(getattr(pytest.mark, tier))
        if item.get_closest_marker("timeout") is None:
            item.add_marker(pytest.mark.timeout(liveness_s(TIMEOUT_S[tier_of(item)])))


class OutsideTheFastTier(AssertionError):
    """A fast-tier test reached for a process, a socket or a zenoh session."""


def _refuse(what: str):
    def refuse(*_args: object, **_kwargs: object):
        raise OutsideTheFastTier(
            f"a fast-tier test {what}: mark it @pytest.mark.integration or move it to "
            "tests/integration/ (tests/tiers.py)")
    return refuse


def _refuse_ip(method_name: str):
    original = getattr(socket.socket, method_name)

    def guarded(self: socket.socket, *args: object, **kwargs: object):
        if self.family in (socket.AF_INET, socket.AF_INET6):
            raise OutsideTheFastTier(
                f"a fast-tier test called socket.{method_name} on an IP socket: mark it "
                "@pytest.mark.integration or move it to tests/integration/ (tests/tiers.py)")
        return original(self, *args, **kwargs)
    return guarded


def forbid_the_outside(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make processes, IP sockets and zenoh sessions fail for the test that runs now."""
    monkeypatch.setattr(subprocess.Popen, "_execute_child", _refuse("started a process"))
    for name in ("fork", "forkpty", "posix_spawn", "posix_spawnp", "system"):
        if hasattr(os, name):
            monkeypatch.setattr(os, name, _refuse(f"called os.{name}"))
    for name in ("bind", "connect", "connect_ex"):
        monkeypatch.setattr(socket.socket, name, _refuse_ip(name))
    try:
        import zenoh
    except ImportError:  # pragma: no cover - zenoh is a dependency
        return
    monkeypatch.setattr(zenoh, "open", _refuse("opened a zenoh session"))
