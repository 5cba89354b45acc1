"""Imported first by the forkserver of ``swarm up``: die with the launcher.

Linux's parent-death signal makes the forkserver get SIGTERM when the
launcher dies, even by SIGKILL; each node it forked has the same arrangement
with the forkserver (``exit_with_parent``), so no node outlives the launcher.
A launcher that is gone already (one that refused its input while its forkserver
was still importing) leaves nothing to serve: the forkserver ends, silently.
"""

import os

from swarm.nodes import base

#: The launcher's pid, which it puts in the forkserver's environment.
LAUNCHER_PID_ENV = "SWARM_LAUNCHER_PID"

try:
    launcher = os.environ.get(LAUNCHER_PID_ENV, "")
    base.exit_with_parent(int(launcher) if launcher.isdigit() else None)
except base.NodeStopped:
    os._exit(0)
base.forkserver_pid = os.getpid()  # what each node forked from here checks its parent against
