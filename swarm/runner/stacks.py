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
#: How long the processes get to write their stacks (s).
STACKS_WAIT_S = 1.0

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
    before (``offset``: what it wrote since is the answer)."""

    pid: int
    log: Path
    offset: int


def ask_for_stacks(out_dir: Path, launcher_pid: int,
                   wait_s: float = STACKS_WAIT_S) -> dict[str, Asked]:
    """Ask the launcher ``launcher_pid`` and every node of ``out_dir``'s ``pids.json``
    still running for their stacks and give them ``wait_s`` to write them; the
    processes asked, by name. A pid of ``pids.json`` is asked only while it is still
    one of the run's (its environment names the launcher), not a process that has
    taken a freed pid since; the launcher only once it has made its log (before it
    has set its handler, SIGUSR1 would end it)."""
    try:
        pids = json.loads((out_dir / "pids.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        pids = {}
    named = {"launcher": launcher_pid, **{n: p for n, p in pids.items()
                                          if n != "launcher" and isinstance(p, int)}}
    asked: dict[str, Asked] = {}
    for name, pid in named.items():
        log = out_dir / "logs" / (LAUNCHER_LOG if name == "launcher" else f"{name}.log")
        if not _of_the_run(pid, launcher_pid) or (name == "launcher" and not log.exists()):
            continue  # a launcher without its log may not take the signal yet: it would end
        offset = log.stat().st_size if log.exists() else 0
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, STACKS_SIGNAL)
            asked[name] = Asked(pid, log, offset)
    if asked:
        time.sleep(wait_s)
    return asked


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
