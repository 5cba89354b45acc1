"""Shared test helpers."""

from __future__ import annotations

import os
import signal
import tomllib
from pathlib import Path

import pytest
from hypothesis import settings

from swarm.bus.session import ReservedPort
from tests.tiers import forbid_the_outside, mark_by_folder, tier_of

#: Property tests: the suite (``ci``, the default) is derandomized, so it gives
#: the same verdict on every run and a machine; ``explore`` searches afresh with
#: 10x the examples (``HYPOTHESIS_PROFILE=explore python -m pytest tests/unit``).
#: A case ``explore`` finds is fixed and kept as an ``@example``.
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, max_examples=600)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

#: Modules not imported here: a command's entry point (it runs it) and the forkserver's
#: guard (it arms the parent-death signal of the process that imports it).
NOT_IMPORTED = {"swarm.cli.__main__", "swarm.nodes.forkserver_guard"}


def import_every_swarm_module() -> None:
    """Import all of ``swarm`` before any test runs. Hypothesis draws some values from
    the constants of the local modules loaded when it draws (``sys.modules``), so the
    examples a property test tries depended on what the tests before it had imported:
    on which tests ran, in which order, in which pytest-xdist worker (one found a
    counterexample only in the whole fast tier). With every module loaded first, a
    derandomized property test tries the same examples however the suite is cut."""
    import importlib
    import pkgutil

    import swarm
    for module in pkgutil.walk_packages(swarm.__path__, "swarm."):
        if module.name not in NOT_IMPORTED:
            importlib.import_module(module.name)


import_every_swarm_module()


def build_matplotlibs_font_list() -> None:
    """Load matplotlib's font list before any test runs. On a machine where matplotlib
    has never run (a fresh CI machine, a new user's), its first import of
    ``font_manager`` builds the list and runs ``fc-list`` for it: inside a fast-tier
    test that is a process started, which the tier refuses (tests/tiers.py), so every
    fast test that made a figure first failed there. Built here, outside any test, it
    is read from matplotlib's cache from then on."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.font_manager  # builds the list, or reads it from the cache


build_matplotlibs_font_list()

#: The tests stop processes with SIGINT, as Ctrl-C does. A suite started as a
#: background job of a script (``nohup … &``) inherits SIGINT ignored, and so would
#: every process it starts if this one kept it so: take it back (a handled signal is
#: reset to the default in a child).
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)



#: Workers ``-n auto`` starts beyond one per core: the integration tier mostly waits
#: (runs paced by ``--rate``, processes starting, deadlines), and with a worker per core
#: the 2 cores were busy about half its time; one more kept them busy (91 %) and took
#: its wall time from 285 s to 239 s on 2 cores (README, "Set up and run the whole test
#: suite").
EXTRA_WORKERS = 1


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int | None:
    """``-n auto`` (pyproject's addopts): pytest-xdist's own count of the cores (its
    hook, which reads them on every platform) plus :data:`EXTRA_WORKERS`;
    ``PYTEST_XDIST_AUTO_NUM_WORKERS`` still decides where it is set (pytest-xdist
    reads it when this returns None)."""
    from xdist.plugin import pytest_xdist_auto_num_workers as per_core

    if os.environ.get("PYTEST_XDIST_AUTO_NUM_WORKERS"):
        return None
    return per_core(config) + EXTRA_WORKERS


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    mark_by_folder(items)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None):
    """A fast-tier test (and the fixtures it sets up) may not reach outside the process
    (tests/tiers.py)."""
    if tier_of(item) != "fast":
        yield
        return
    with pytest.MonkeyPatch.context() as patch:
        forbid_the_outside(patch)
        yield


ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
EXPERIMENTS = [f"exp{i}" for i in range(1, 8)]


@pytest.fixture(scope="session")
def paper_experiments() -> dict:
    with open(ROOT / "docs" / "reference" / "experiments.toml", "rb") as fh:
        return tomllib.load(fh)


@pytest.fixture
def reserved_port():
    """``take()``: a TCP port on 127.0.0.1 for a process the test starts, held
    (:class:`ReservedPort`) until the test ends, so that nothing else on the machine
    takes it before that process listens on it."""
    held: list[ReservedPort] = []

    def take() -> int:
        held.append(ReservedPort())
        return held[-1].port

    yield take
    for port in held:
        port.close()


@pytest.fixture
def short_tmp():
    """A private, empty folder with a short path (under ``/tmp``), removed after the
    test: a ``TMPDIR`` whose forkserver socket fits in a Unix socket's path, wherever
    pytest's own ``tmp_path`` is (under pytest-xdist it is ≈ 80 bytes long already)."""
    import shutil
    import tempfile
    folder = Path(tempfile.mkdtemp(prefix="swt-", dir="/tmp"))
    yield folder
    shutil.rmtree(folder, ignore_errors=True)
