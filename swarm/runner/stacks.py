"""Where the processes of a distributed run are: each asked (STACKS_SIGNAL,
:func:`swarm.process.dump_stacks_on_signal`) writes every Python thread's stack to
its log in the run folder, ``logs/<name>.log`` (the launcher's ``logs/launcher.log``).

A run stopped at its time limit (:func:`swarm.run`'s ``timeout_s``, a sweep's
``run_timeout_s``) is asked first, so that its logs say where it was stuck; ``kill
-USR1`` on a pid of ``pids.json`` does the same for one process by hand.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from swarm.process import STACKS_SIGNAL, dump_stacks_on_signal
from swarm.runner.nodeserver import LAUNCHER_PID_ENV

#: The launcher's log in the run folder: where it writes its stacks.
LAUNCHER_LOG = "launcher.log"
#: How long the processes get to write their stacks, at most (s; each takes
#: milliseconds, a starved one longer), and how often their logs are looked at.
STACKS_WAIT_S = 5.0
ANSWER_POLL_S = 0.02

_launcher_log: IO[bytes] | None = None  # kept open: faulthandler writes to its descriptor


def launcher_stacks_to(logs: Path) -> None:
    """From now on this process (the launcher) writes its stacks to
    ``logs/launcher.log``, not to its standard error."""
    global _launcher_log
    logs.mkdir(parents=True, exist_ok=True)
    fd = os.open(logs / LAUNCHER_LOG, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
    log = os.fdopen(fd, "ab")  # open for the process's life
    dump_stacks_on_signal(log)
    if _launcher_log is not None:
        _launcher_log.close()
    _launcher_log = log


@dataclass(frozen=True)
class Asked:
    """A process asked for its stacks: its ``pid``, its ``log``, and the log's size
    before (``offset``, -1 if there was none: what it wrote since is the answer)."""

    pid: int
    log: Path
    offset: int


def ask_for_stacks(out_dir: Path, launcher_pid: int,
                   wait_s: float = STACKS_WAIT_S) -> dict[str, Asked]:
    """Ask the launcher ``launcher_pid`` and every node of ``out_dir``'s ``pids.json``
    still running for their stacks, and wait until each has written to its log (or
    ``wait_s`` has passed); the processes asked, by name. A process is asked only if
    it is still one of the run's (its environment names the launcher: not a process
    that has taken a freed pid since) and has its handler set (the kernel says it
    catches the signal, which would end one that does not: a launcher still starting).
    A launcher hung before its run folder was made writes to its standard error."""
    try:
        pids = json.loads((out_dir / "pids.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        pids = {}
    named = {"launcher": launcher_pid, **{n: p for n, p in pids.items()
                                          if n != "launcher" and isinstance(p, int)}}
    asked: dict[str, Asked] = {}
    for name, pid in named.items():
        log = out_dir / "logs" / (LAUNCHER_LOG if name == "launcher" else f"{name}.log")
        if not _of_the_run(pid, launcher_pid) or not catches_signal(pid, STACKS_SIGNAL):
            continue
        offset = _log_size(log)
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, STACKS_SIGNAL)
            asked[name] = Asked(pid, log, offset)
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline and \
            any(_log_size(a.log) <= a.offset for n, a in asked.items() if n != "launcher"
                or a.log.exists()):
        time.sleep(ANSWER_POLL_S)
    return asked


def _log_size(log: Path) -> int:
    """``log``'s size in bytes, -1 while it does not exist (supervisor's ``file_size``,
    not imported: that module brings zenoh and the node code into :func:`swarm.run`'s
    process, which needs neither)."""
    try:
        return log.stat().st_size
    except OSError:
        return -1


def catches_signal(pid: int, signum: int) -> bool:
    """Whether process ``pid`` has a handler for ``signum`` (``SigCgt`` of its
    ``/proc/<pid>/status``)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text(encoding="utf-8")
        mask = next(line.split()[1] for line in status.splitlines()
                    if line.startswith("SigCgt:"))
        return bool(int(mask, 16) >> (signum - 1) & 1)
    except (OSError, StopIteration, IndexError, ValueError):
        return False


def _of_the_run(pid: int, launcher_pid: int) -> bool:
    """Whether ``pid`` is the launcher or a node of its run (the forkserver's
    environment, which each node has, names the launcher)."""
    if pid == launcher_pid:
        return True
    try:
        env = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    except OSError:
        return False
    return f"{LAUNCHER_PID_ENV}={launcher_pid}".encode() in env
