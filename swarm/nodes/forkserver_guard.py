"""Imported first by the forkserver of ``swarm up``: die with the launcher.

Linux's parent-death signal makes the forkserver get SIGTERM when the
launcher dies, even by SIGKILL; each node it forked has the same arrangement
with the forkserver (``exit_with_parent``), so no node outlives the launcher.
A launcher that is gone already (one that refused its input while its forkserver
was still importing) leaves nothing to serve: the forkserver ends, silently.

That signal also removes the forkserver's folder (multiprocessing's ``pymp-*``,
with its socket): a launcher that ends normally removes it itself, one that is
killed could not, and left it in the temporary folder. Each node forked from here
sets SIGTERM back to its default first thing (``node_entry``).
"""

import os
import shutil
import signal
from types import FrameType

from swarm.nodes import base
from swarm.process import dump_stacks_on_signal

#: The launcher's pid, which it puts in the forkserver's environment.
LAUNCHER_PID_ENV = "SWARM_LAUNCHER_PID"
#: The forkserver's folder, which the launcher puts in its environment too.
FOLDER_ENV = "SWARM_FORKSERVER_DIR"


def _end(signum: int, _frame: FrameType | None) -> None:
    """SIGTERM in the forkserver (its launcher is gone): remove its folder, end."""
    folder = os.environ.get(FOLDER_ENV, "")
    if os.getpid() == base.forkserver_pid and os.path.basename(folder).startswith("pymp-"):
        shutil.rmtree(folder, ignore_errors=True)
    os._exit(128 + signum)


try:
    launcher = os.environ.get(LAUNCHER_PID_ENV, "")
    base.exit_with_parent(int(launcher) if launcher.isdigit() else None)
except base.NodeStopped:  # its launcher removes the folder as it exits (if not killed)
    os._exit(0)
base.forkserver_pid = os.getpid()  # what each node forked from here checks its parent against
signal.signal(signal.SIGTERM, _end)
dump_stacks_on_signal()  # kill -USR1 (swarm.process): to fd 2, each forked node's log
