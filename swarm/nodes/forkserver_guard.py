"""Imported first by the forkserver of ``swarm up``: die with the launcher.

Linux's parent-death signal makes the forkserver get SIGTERM when the
launcher dies, even by SIGKILL; each node it forked has the same arrangement
with the forkserver (``exit_with_parent``), so no node outlives the launcher.
A launcher that is gone already (one that refused its input while its forkserver
was still importing) leaves nothing to serve: the forkserver ends, silently.
"""

import os

from swarm.nodes.base import NodeStopped, exit_with_parent

try:
    exit_with_parent()
except NodeStopped:
    os._exit(0)
