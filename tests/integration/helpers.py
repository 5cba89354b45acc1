"""Running the real CLI in subprocesses, and reading what it wrote."""

from __future__ import annotations

import itertools
import math
import os
import subprocess
import sys
import tempfile
import time
import tomllib
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest
import tomli_w

from tests.integration.stuck import stuck_report
from tests.results import load_result  # noqa: F401  (every test reading a result checks it)
from tests.tiers import liveness_s

ROOT = Path(__file__).resolve().parents[2]

#: exp7 with the leader's goal in front of the wall (x = 4.5 m, the wall's cells at
#: 5.5) instead of beyond it: the same robots, starts, formation and obstacles,
#: converged at t = 19.45 s instead of 52.55 s, for a test that needs a paced run to
#: act in but not the paper's whole experiment (``config_variant(folder, "exp7",
#: NEAR_GOAL)``; exp3 starts as exp7 does and converges at 19.85 s with it).
NEAR_GOAL: dict[str, Any] = {"leader.goal": [4.5, 5.5, 0.0]}


#: How long a paced run is kept open (``--wait-for-joins``) for its joiners to start,
#: connect and be admitted (s of wall time on an idle machine; scale it with
#: liveness_s). 6 s had been too little once on a loaded machine (the integration
#: tier and two busy loops on the 2 cores): a run ended "converged, but parked" before
#: its joiner's request came.
JOINER_WALL_S = 12.0


def config_variant(folder: Path, base: str | Path, changes: dict[str, Any],
                   name: str | None = None) -> Path:
    """Config ``base`` (a name under configs/, or a path) with ``changes`` made, by
    dotted key (``{"sim.max_time_s": 60.0}``), written to ``folder``; its path.
    ``name`` renames the run (the file is named after it)."""
    path = ROOT / "configs" / f"{base}.toml" if isinstance(base, str) else base
    doc = tomllib.loads(path.read_text())
    for dotted, value in changes.items():
        *tables, key = dotted.split(".")
        table = doc
        for t in tables:
            table = table.setdefault(t, {})
        table[key] = value
    if name is not None:
        doc["name"] = name
    out = folder / f"{doc['name']}.toml"
    out.write_text(tomli_w.dumps(doc))
    return out


def at_once(**scenarios: Callable[[], Any]) -> dict[str, Future[Any]]:
    """Run independent scenarios of one test file each on a thread of its own, all at
    once, and return when every one has ended: name -> its future (``.result()`` gives
    what it returned, or raises what it raised, in the test that reads it).

    For paced runs (``--rate``) that mostly wait on the wall clock: two such runs of
    exp7 side by side take the wall time of one, where the suite ran them one after
    the other. Each scenario must own everything it touches (its run folder, its
    ports, its processes): only the wall clock is shared."""
    with ThreadPoolExecutor(max_workers=len(scenarios), thread_name_prefix="scenario") as pool:
        futures = {name: pool.submit(scenario) for name, scenario in scenarios.items()}
    return futures


def swarm_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "swarm.cli", *args]


def swarm_env() -> dict[str, str]:
    """The environment of a ``swarm`` command a test starts: this one's, with a fixed
    terminal width and zenoh's runtimes as swarm sets them (none of the caller's
    ``ZENOH_RUNTIME``)."""
    return {**{k: v for k, v in os.environ.items() if k != "ZENOH_RUNTIME"}, "COLUMNS": "120"}


def run_swarm(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """Run ``swarm ARGS`` to its end; one that has not ended in ``timeout`` s (scaled:
    :func:`liveness_s`) fails the test with where each of its processes was
    (:func:`tests.integration.stuck.stuck_report`), and is killed (its nodes end with
    it). Its output goes to files, not pipes: no process it leaves holds them. Keep
    ``timeout`` below the tier's own (300 s): pytest-timeout's failure has no report.
    Whatever ends the wait (pytest-timeout, Ctrl-C), the command does not outlive it."""
    with tempfile.TemporaryDirectory(prefix="swarm-cmd-") as tmp:
        out, err = Path(tmp, "stdout"), Path(tmp, "stderr")
        with out.open("wb") as stdout, err.open("wb") as stderr:
            proc = subprocess.Popen(swarm_cmd(*args), stdout=stdout, stderr=stderr,
                                    cwd=ROOT, env=swarm_env())
        report = None
        try:
            code = proc.wait(liveness_s(timeout))
        except subprocess.TimeoutExpired:
            report = stuck_report(_out_of(args), proc.pid, err)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        if report is not None:
            pytest.fail(f"swarm {' '.join(args[:1])} did not end in {liveness_s(timeout):.0f} s;"
                        f" where its processes were:\n{report}", pytrace=False)
        return subprocess.CompletedProcess(swarm_cmd(*args), code,
                                           out.read_text(errors="replace"),
                                           err.read_text(errors="replace"))


def _out_of(args: tuple[str, ...]) -> Path | None:
    """The run folder ``--out`` names in ``args``, if any."""
    for flag, value in itertools.pairwise(args):
        if flag == "--out":
            return Path(value)
    return None


class SwarmProcess(subprocess.Popen):
    """A ``swarm`` command a test started (:func:`start_swarm`): a wait for it that
    times out (``wait``, ``communicate``) raises TimeoutExpired as any Popen does, with
    a note of where each process of its run was (``--out``'s folder:
    :func:`tests.integration.stuck.stuck_report`), which pytest shows in the failure."""

    def __init__(self, args: list[str], out_dir: Path | None, **kwargs: Any) -> None:
        super().__init__(args, **kwargs)
        self.out_dir = out_dir

    def wait(self, timeout: float | None = None) -> int:
        try:
            return super().wait(timeout)
        except subprocess.TimeoutExpired as exc:
            self._note(exc)
            raise

    def communicate(self, input: Any = None, timeout: float | None = None) -> Any:
        try:
            return super().communicate(input, timeout)
        except subprocess.TimeoutExpired as exc:
            self._note(exc)
            raise

    def _note(self, exc: subprocess.TimeoutExpired) -> None:
        if self.out_dir is not None and not getattr(exc, "swarm_noted", False):
            exc.swarm_noted = True  # type: ignore[attr-defined]  # communicate waits too
            exc.add_note(f"where its processes were:\n{stuck_report(self.out_dir, self.pid)}")


def start_swarm(*args: str) -> SwarmProcess:
    return SwarmProcess(swarm_cmd(*args), _out_of(args), stdout=subprocess.PIPE,
                        stderr=subprocess.PIPE, text=True, cwd=ROOT, env=swarm_env())


#: The names of zenoh's runtimes, as its threads are named (``rx-0``, ...).
ZENOH_RUNTIMES = ("app", "acc", "rx", "tx", "net")


def zenoh_runtimes(pid: int) -> set[str]:
    """The zenoh runtimes process ``pid`` has threads of now (a thread may end while
    it is being read: it is left out; a process that is gone has none)."""
    found: set[str] = set()
    try:
        tasks = list(Path(f"/proc/{pid}/task").iterdir())
    except OSError:
        return found
    for task in tasks:
        try:
            runtime = (task / "comm").read_text().strip().split("-")[0]
        except OSError:
            continue
        if runtime in ZENOH_RUNTIMES:
            found.add(runtime)
    return found


def zenoh_runtimes_once_sending(proc: subprocess.Popen, seconds: float = 30.0) -> set[str]:
    """The zenoh runtimes of ``proc`` once it has threads of ``app`` and ``tx``: it has
    sent, so its session is open, and zenoh's default runtimes (rx, ...) would have
    started by then too."""
    deadline = time.monotonic() + liveness_s(seconds)
    while not {"app", "tx"} <= zenoh_runtimes(proc.pid):
        assert time.monotonic() < deadline and proc.poll() is None, "no session"
        time.sleep(0.05)
    return zenoh_runtimes(proc.pid)


def kill_if_running(proc: subprocess.Popen) -> None:
    """SIGKILL a process a test is leaving still running, and reap it (reading its
    pipes, so nothing is left behind or blocked on them)."""
    if proc.poll() is None:
        proc.kill()
        proc.communicate()


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is dead for our purposes
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def still_alive_after(pids: dict[str, int], seconds: float) -> list[str]:
    """Wait up to ``seconds`` for every process to be gone; the names of those left."""
    import time

    deadline = time.monotonic() + liveness_s(seconds)
    while True:
        alive = [name for name, pid in pids.items() if pid_alive(pid)]
        if not alive or time.monotonic() > deadline:
            return alive
        time.sleep(0.1)


def assert_poses_equal_in_process(mcap: Path, config: Path, run_id: str | None = None,
                                  seed: int | None = None, besides: tuple[str, ...] = ()
                                  ) -> None:
    """The clocks in ``mcap`` (of run ``run_id``; any run if None) hold, tick by tick,
    exactly the poses of the in-process run of ``config``: bit for bit, no tolerance.
    ``besides``: robots the run had that the config has not (an attacker's, parked where
    it changes nobody's path), left out of the comparison."""
    import numpy as np

    from swarm.config import load_config, to_scenario
    from swarm.logs.reader import iter_messages
    from swarm.runner.inprocess import run_in_process

    cfg = load_config(config)
    reference = run_in_process(to_scenario(cfg), cfg.sim.seed if seed is None else seed
                               ).trajectory
    clocks = [m.msg for m in iter_messages(mcap) if m.topic.endswith("/clock") and
              (run_id is None or m.topic == f"swarm/{run_id}/clock")]
    expected = reference.as_array()  # NaN where a joiner was not there yet
    assert [c["tick"] for c in clocks] == list(range(len(expected)))
    assert all(set(c["poses"]) - set(besides) <= set(reference.robot_ids) for c in clocks)
    nan = [math.nan] * 3
    streamed = np.array([[c["poses"].get(r, nan) for r in reference.robot_ids]
                         for c in clocks])
    assert streamed.shape == expected.shape
    # same code, float64 on the wire; a robot in a clock is in the reference's tick too
    assert np.array_equal(streamed, expected, equal_nan=True)


def foxglove_view(mcap: Path) -> dict[str, list[bytes]]:
    """The Foxglove channels that come from the lockstep (poses, the scene), in order."""
    from swarm.logs.reader import iter_messages
    out: dict[str, list[bytes]] = {}
    for m in iter_messages(mcap):
        if m.topic.startswith(("/foxglove/pose/", "/foxglove/scene")):
            out.setdefault(m.topic, []).append(m.data)
    return out
