"""A run that does not end says where each of its processes is (kill -USR1), and a
test that waits on one in vain shows it (tests/integration/stuck.py)."""

from __future__ import annotations

import json
import subprocess
import time

import pytest

from tests.integration.helpers import (
    config_variant,
    kill_if_running,
    run_swarm,
    start_swarm,
    swarm_cmd,
    swarm_env,
)
from tests.integration.stuck import by_process, stuck_report, summarise_stacks
from tests.tiers import liveness_s

#: f1's loop sleeps from t = 0.5 s for 120 s of wall; world waits 60 s before it parks
#: it: the run stands inside its ticks, every process up.
F1_HANGS = {"faults.hangs": [{"robot": "f1", "at_s": 0.5, "wall_s": liveness_s(120.0)}],
            "sim.tick_deadline_s": liveness_s(60.0)}
#: f1's main thread in its hang: the loop's own frame innermost (time.sleep is native).
IN_THE_HANG = "\n  clock_loop (controller.py:"


def _wait_for(what, seconds: float) -> None:
    end = time.monotonic() + seconds
    while not what():
        assert time.monotonic() < end, f"not within {seconds:g} s"
        time.sleep(0.1)


def test_each_process_of_a_stuck_run_says_where_it_is(tmp_path):
    cfg = config_variant(tmp_path, "exp7", F1_HANGS)
    out, err = tmp_path / "run", tmp_path / "launcher.err"
    with err.open("wb") as stderr:
        launcher = subprocess.Popen(swarm_cmd("up", str(cfg), "--out", str(out)),
                                    stdout=subprocess.DEVNULL, stderr=stderr,
                                    env=swarm_env())
    try:
        _wait_for(lambda: (out / "pids.json").exists(), liveness_s(30.0))
        reports: list[str] = []

        def f1_in_its_hang() -> bool:  # from t = 0.5 s f1's loop sleeps (native)
            reports.append(stuck_report(out, launcher.pid, err))
            return IN_THE_HANG in by_process(reports[-1]).get("f1", "")

        _wait_for(f1_in_its_hang, liveness_s(30.0))
        assert launcher.poll() is None and "Fatal" not in (out / "logs" / "f1.log").read_text()
    finally:
        launcher.kill()
        launcher.wait()
    blocks = by_process(reports[-1])
    nodes = set(json.loads((out / "pids.json").read_text())) - {"launcher"}
    assert set(blocks) == {"launcher", *nodes}
    for name, lines in blocks.items():
        assert "state gone" not in lines and "(no stacks)" not in lines, (name, lines)
    assert "pump (distributed.py:" in blocks["launcher"]


def test_a_thread_is_summed_up_by_its_innermost_frames(tmp_path):
    import faulthandler
    import threading

    parked = threading.Event()
    release = threading.Event()

    def held() -> None:
        parked.set()
        release.wait()

    helper = threading.Thread(target=held)
    helper.start()
    parked.wait()
    try:
        with (tmp_path / "dump").open("w") as f:
            faulthandler.dump_traceback(f, all_threads=True)
    finally:
        release.set()
        helper.join()
    lines = summarise_stacks((tmp_path / "dump").read_text())
    # the main thread first; the helper without threading's own frames (pytest-xdist
    # has a thread of its own besides)
    assert lines[0].startswith("test_a_thread_is_summed_up_by_its_innermost_frames "
                               "(test_stuck.py:"), lines
    helper_line = next(line for line in lines if "held (test_stuck.py:" in line)
    assert helper_line.startswith("held (") and "threading.py" not in helper_line, lines
    assert all(line.count(" < ") <= 3 for line in lines)


def test_a_command_that_does_not_end_fails_its_test_with_the_report(tmp_path):
    cfg = config_variant(tmp_path, "exp7", F1_HANGS)
    with pytest.raises(pytest.fail.Exception) as failed:
        run_swarm("up", str(cfg), "--out", str(tmp_path / "run"), timeout=20.0)
    message = str(failed.value)
    assert message.startswith("swarm up did not end in ")
    assert "\nworld (pid " in message and "\nf1 (pid " in message
    assert "\n  " in message  # a thread's line


def test_a_wait_that_times_out_notes_where_the_run_was(tmp_path):
    cfg = config_variant(tmp_path, "exp7", F1_HANGS)
    proc = start_swarm("up", str(cfg), "--out", str(tmp_path / "run"))
    try:
        with pytest.raises(subprocess.TimeoutExpired) as waited:
            proc.communicate(timeout=liveness_s(20.0))
    finally:
        kill_if_running(proc)
    (note,) = waited.value.__notes__  # once, though communicate waits as well
    assert note.startswith("where its processes were:\nlauncher (pid ")
    assert "\nworld (pid " in note and "\nf1 (pid " in note


def test_only_processes_of_the_run_are_asked_and_the_launcher_once_it_can_take_it(tmp_path):
    """SIGUSR1 ends a process that has not set a handler for it: a launcher still
    starting (no logs/launcher.log yet), or a pid of pids.json that another process has
    taken since, is left alone."""
    from swarm.runner.stacks import ask_for_stacks

    starting = subprocess.Popen(["sleep", "30"])  # no handler for SIGUSR1: it would end
    stranger = subprocess.Popen(["sleep", "30"])  # not of the run: no SWARM_LAUNCHER_PID
    try:
        (tmp_path / "pids.json").write_text(json.dumps({"launcher": starting.pid,
                                                        "f1": stranger.pid}))
        assert ask_for_stacks(tmp_path, starting.pid, wait_s=0.0) == {}
        time.sleep(liveness_s(1.0))  # a signal sent would have ended them by now
        assert starting.poll() is None and stranger.poll() is None
    finally:
        for proc in (starting, stranger):
            proc.kill()
            proc.wait()
