"""``swarm up`` as a child process of Python code (:func:`swarm.run`, a sweep's
distributed runs), bounded and with its output in files.

Not pipes: a pipe stays open while any process that inherited it lives, so a
straggler of the run (its forkserver, a node) could keep a reader of the pipe waiting
after ``swarm up`` itself had ended. A child still going at its time limit is
stopped as Ctrl-C stops it (SIGINT: every process of the run stopped, its log
finished), and killed if it has not ended STOP_GRACE_S later (its nodes then die with
its forkserver, ``swarm.nodes.forkserver_guard``). So is a child whose caller is
interrupted or fails while waiting: the run never outlives the call. Before a run
past its limit is stopped, each of its processes writes the stacks of its threads to
its log (:mod:`swarm.runner.stacks`): where it was stuck.
"""

from __future__ import annotations

import contextlib
import signal
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from swarm.runner.stacks import ask_for_stacks

#: How long ``swarm up`` gets to stop its processes and finish its log after the
#: SIGINT of a run past its limit (its own stop takes a few seconds: the nodes'
#: grace, the router's close), before it is killed (s).
STOP_GRACE_S = 30.0
#: The exit codes of a ``swarm up`` that ran its run to the end (it succeeded, or
#: ran and did not): a child stopped at its limit that exits with one of them had
#: ended on its own in that moment (its ``result.json`` written).
RAN_TO_THE_END = (0, 1)


@dataclass(frozen=True)
class UpExit:
    """How the child ended: its exit ``code``, whether it was ``stopped`` at the limit
    (its code then says whether it ended on its own all the same: :data:`RAN_TO_THE_END`),
    its ``pid`` (reaped) and the last line it wrote to stderr ("" if none)."""

    code: int
    stopped: bool
    pid: int
    last_line: str

    @property
    def timed_out(self) -> bool:
        """Stopped at the limit before it had ended on its own."""
        return self.stopped and self.code not in RAN_TO_THE_END


def run_up_child(argv: list[str], timeout_s: float | None,
                 grace_s: float = STOP_GRACE_S, out_dir: Path | None = None) -> UpExit:
    """Run ``argv`` (``python -m swarm.cli up ...``) to its end, or until ``timeout_s``
    (None: no limit) and then stop it (``grace_s``: SIGINT to SIGKILL); its output goes
    to a temporary folder's files. With ``out_dir`` (the run's folder) each process of
    a run past its limit first writes where it is to its log (:mod:`swarm.runner.stacks`)."""
    with tempfile.TemporaryDirectory(prefix="swarm-up-") as folder:
        err_path = Path(folder) / "stderr"
        with open(Path(folder) / "stdout", "wb") as out, open(err_path, "wb") as err:
            child = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=out, stderr=err)
            stopped = False
            try:
                child.wait(timeout_s)
            except subprocess.TimeoutExpired:
                stopped = True
                try:
                    if out_dir is not None:
                        with contextlib.suppress(Exception):  # a help, never in the way
                            ask_for_stacks(out_dir, child.pid)
                finally:  # a Ctrl-C in that wait too: the run does not outlive us
                    stop_child(child, grace_s)
            except BaseException:  # Ctrl-C here, or an error: the run does not outlive us
                stop_child(child, grace_s)
                raise
        said = err_path.read_text(encoding="utf-8", errors="replace").strip()
    return UpExit(int(child.returncode), stopped, child.pid,
                  said.splitlines()[-1] if said else "")


def stop_child(child: subprocess.Popen[bytes], grace_s: float) -> None:
    """SIGINT ``child``, then SIGKILL it if it has not ended within ``grace_s`` (or if
    this wait is itself interrupted); it is reaped either way."""
    try:
        child.send_signal(signal.SIGINT)
        child.wait(grace_s)
    except subprocess.TimeoutExpired:
        pass
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
