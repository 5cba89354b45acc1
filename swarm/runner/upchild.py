"""``swarm up`` as a child process of Python code (:func:`swarm.run`, a sweep's
distributed runs), bounded and with its output in files.

Not pipes: a pipe stays open while any process that inherited it lives, so a
straggler of the run (its forkserver, a node) could keep a reader of the pipe waiting
after ``swarm up`` itself had ended. A child still going at its time limit is
stopped as Ctrl-C stops it (SIGINT: every process of the run stopped, its log
finished), and killed if it has not ended STOP_GRACE_S later (its nodes then die with
its forkserver, ``swarm.nodes.forkserver_guard``).
"""

from __future__ import annotations

import signal
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

#: How long ``swarm up`` gets to stop its processes and finish its log after the
#: SIGINT of a run past its limit (its own stop takes a few seconds: the nodes'
#: grace, the router's close), before it is killed (s).
STOP_GRACE_S = 30.0


@dataclass(frozen=True)
class UpExit:
    """How the child ended: ``code`` (None: still going at the limit, then stopped),
    its ``pid`` (reaped) and the last line it wrote to stderr ("" if none)."""

    code: int | None
    pid: int
    last_line: str


def run_up_child(argv: list[str], timeout_s: float | None) -> UpExit:
    """Run ``argv`` (``python -m swarm.cli up ...``) to its end, or until ``timeout_s``
    (None: no limit) and then stop it; its output goes to a temporary folder's files."""
    with tempfile.TemporaryDirectory(prefix="swarm-up-") as folder:
        err_path = Path(folder) / "stderr"
        with open(Path(folder) / "stdout", "wb") as out, open(err_path, "wb") as err:
            child = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=out, stderr=err)
            try:
                code: int | None = child.wait(timeout_s)
            except subprocess.TimeoutExpired:
                code = None
                child.send_signal(signal.SIGINT)
                try:
                    child.wait(STOP_GRACE_S)
                except subprocess.TimeoutExpired:
                    child.kill()
                    child.wait()
            except BaseException:  # Ctrl-C here, or an error: the run does not outlive us
                child.kill()
                child.wait()
                raise
        said = err_path.read_text(encoding="utf-8", errors="replace").strip()
    return UpExit(code, child.pid, said.splitlines()[-1] if said else "")
