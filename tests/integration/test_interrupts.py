"""Ctrl-C and a killed launcher: nothing hangs, nothing is left, the log is readable."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from mcap.reader import make_reader

from tests.conftest import CONFIGS
from tests.integration.helpers import (
    NEAR_GOAL,
    config_variant,
    kill_if_running,
    load_result,
    pid_alive,
    start_swarm,
    still_alive_after,
    swarm_cmd,
)
from tests.tiers import liveness_s


def wait_for(path, timeout=30.0):
    deadline = time.monotonic() + liveness_s(timeout)
    while not path.exists():
        assert time.monotonic() < deadline, f"{path} never appeared"
        time.sleep(0.05)


def wait_for_ticks(mcap_path, minimum_bytes=100_000, timeout=30.0):
    """Until the log holds ``minimum_bytes`` (100 kB: about 7 s of exp7)."""
    deadline = time.monotonic() + liveness_s(timeout)
    while not (mcap_path.exists() and mcap_path.stat().st_size > minimum_bytes):
        assert time.monotonic() < deadline, "the run never got going"
        time.sleep(0.1)


def test_sigint_mid_run_stops_everything_within_5s(tmp_path):
    out = tmp_path / "run"
    proc = start_swarm("up", str(CONFIGS / "exp7.toml"), "--rate", "4", "--out", str(out))
    try:
        wait_for(out / "pids.json")
        wait_for_ticks(out / "run.mcap")  # a few seconds of the run are on disk
        pids = json.loads((out / "pids.json").read_text())
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=liveness_s(10))
        elapsed = time.monotonic() - t0
    finally:
        kill_if_running(proc)
    assert elapsed < 5.0, f"took {elapsed:.1f} s to stop"
    assert proc.returncode == 130
    assert [n for n, pid in pids.items() if n != "launcher" and pid_alive(pid)] == []
    with open(out / "run.mcap", "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()  # only a finished file has one
        assert summary is not None
        assert summary.statistics.message_count > 500
        topics = {c.topic for c in summary.channels.values()}
    assert any(t.endswith("/clock") for t in topics)
    assert not (out / "result.json").exists()



def test_sigint_stops_a_launcher_started_with_sigint_ignored(tmp_path):
    """A script's background job (``swarm up … &``) starts with SIGINT ignored; the
    launcher takes it back, so SIGINT still stops the run (exit 130, nobody left)."""
    out = tmp_path / "run"
    ignoring = [sys.executable, "-c", "import os, signal, sys; "
                "signal.signal(signal.SIGINT, signal.SIG_IGN); os.execv(sys.argv[1], sys.argv[1:])",
                *swarm_cmd("up", str(CONFIGS / "exp7.toml"), "--rate", "4", "--out", str(out))]
    proc = subprocess.Popen(ignoring, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    try:
        wait_for(out / "pids.json")
        wait_for_ticks(out / "run.mcap")
        pids = json.loads((out / "pids.json").read_text())
        ignored = int(Path(f"/proc/{proc.pid}/status").read_text().split("SigIgn:")[1].split()[0],
                      16)
        assert not ignored & (1 << (signal.SIGINT - 1))  # it is handled, not ignored
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=liveness_s(10))
    finally:
        kill_if_running(proc)
    assert proc.returncode == 130, err
    assert [n for n, pid in pids.items() if n != "launcher" and pid_alive(pid)] == []

def test_killed_launcher_leaves_no_orphans_and_takes_the_forkserver_too(tmp_path, short_tmp):
    """The router lives in the launcher: every node must notice and exit, none hang;
    the forkserver's folder (``pymp-*``) goes with the forkserver."""
    out = tmp_path / "run"
    tmp = short_tmp
    proc = subprocess.Popen(swarm_cmd("up", str(CONFIGS / "exp7.toml"), "--rate", "2",
                                      "--out", str(out)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "TMPDIR": str(tmp), "COLUMNS": "120"})
    try:
        wait_for(out / "pids.json")
        time.sleep(1.0)
        pids = json.loads((out / "pids.json").read_text())
        pids.pop("launcher")
        pids.update({f"forkserver {p}": int(p) for p in os.listdir("/proc") if p.isdigit()
                     and _parent(int(p)) == proc.pid and "forkserver" in _cmdline(int(p))})
        assert any(name.startswith("forkserver") for name in pids)
        assert [p.name[:5] for p in tmp.iterdir()] == ["pymp-"]
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=liveness_s(5))
        left = still_alive_after(pids, 5.0)
    finally:
        kill_if_running(proc)
    assert left == [], f"orphans left: {left}"
    assert list(tmp.iterdir()) == []


def _parent(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return int(fh.read().split(")")[-1].split()[1])
    except OSError:
        return -1


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            return fh.read().decode(errors="replace")
    except OSError:
        return ""


def test_sigterm_stops_an_in_process_run_and_its_log_is_finished(tmp_path):
    """SIGTERM is Ctrl-C for the in-process run too: exit 130, run.mcap finalised,
    no result.json."""
    out = tmp_path / "run"
    proc = start_swarm("up", str(CONFIGS / "swarm128.toml"), "--in-process", "--out", str(out))
    try:
        wait_for_ticks(out / "run.mcap", minimum_bytes=250_000, timeout=60.0)
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=liveness_s(30))
    finally:
        kill_if_running(proc)
    assert proc.returncode == 130
    with open(out / "run.mcap", "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    counts = {summary.channels[c].topic.split("/")[-1]: n
              for c, n in summary.statistics.channel_message_counts.items()}
    assert counts["clock"] > 20  # 250 kB of ticks: clock, notes, cmds each
    assert counts["clock"] - counts["notes"] in (0, 1)  # stopped between the two
    assert counts["notes"] - counts["cmds"] in (0, 1)  # or before the tick's commands
    assert counts["clock"] - counts["cmds"] in (0, 1)
    assert not (out / "result.json").exists()


#: The ``swarm`` console script (``swarm.command:main``), run from this interpreter.
CONSOLE_SCRIPT = [sys.executable, "-c", "from swarm.command import main; main()"]


def test_the_console_script_leaves_no_temporary_files(tmp_path, short_tmp):
    """``swarm up`` starts its forkserver before anything else; the forkserver's
    folder (multiprocessing's ``pymp-*``, with its socket) goes when the run ends,
    and a refused command says its one line and nothing else (the forkserver,
    still importing when the launcher had gone, ends silently)."""
    tmp = short_tmp
    env = {**os.environ, "TMPDIR": str(tmp), "COLUMNS": "120"}
    cfg = config_variant(tmp_path, "exp7", NEAR_GOAL)
    ok = subprocess.run([*CONSOLE_SCRIPT, "up", str(cfg), "--out",
                         str(tmp_path / "run")], capture_output=True, text=True, env=env,
                        timeout=liveness_s(120))
    assert ok.returncode == 0, ok.stderr
    load_result(tmp_path / "run")  # there, and held to the schema
    bad = subprocess.run([*CONSOLE_SCRIPT, "up", str(CONFIGS / "exp7.toml"), "--rate", "fast",
                          "--out", str(tmp_path / "bad")], capture_output=True, text=True,
                         env=env, timeout=liveness_s(60))
    assert bad.returncode == 2
    assert bad.stderr.strip() == "swarm: error: --rate: must be 'max' or a number > 0 " \
                                 "(got 'fast')"
    assert sorted(p.name for p in tmp.iterdir()) == []


def test_a_tmpdir_too_long_for_a_unix_socket_still_runs_and_leaves_nothing(tmp_path):
    """The forkserver's socket lives in multiprocessing's folder under ``TMPDIR``; one
    longer than a Unix socket's path can hold (seen: pytest-xdist's temporary folders)
    was a traceback ("AF_UNIX path too long"). The socket goes under /tmp then, the
    run completes, and nothing is left in ``TMPDIR`` (the folder under /tmp is removed
    by the same code as in the tests above, which can tell it from other runs')."""
    tmp = tmp_path / ("t" * 90)
    tmp.mkdir()
    assert len(os.fsencode(tmp)) > 107
    env = {**os.environ, "TMPDIR": str(tmp), "COLUMNS": "120"}
    cfg = config_variant(tmp_path, "exp7", NEAR_GOAL)
    ok = subprocess.run([*CONSOLE_SCRIPT, "up", str(cfg), "--out", str(tmp_path / "run")],
                        capture_output=True, text=True, env=env, timeout=liveness_s(120))
    assert ok.returncode == 0, ok.stderr
    load_result(tmp_path / "run")
    assert list(tmp.iterdir()) == []
