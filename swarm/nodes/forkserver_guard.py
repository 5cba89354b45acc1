"""Imported first by the forkserver of ``swarm up``: die with the launcher.

Linux's parent-death signal makes the forkserver get SIGTERM when the
launcher dies, even by SIGKILL; each node it forked has the same arrangement
with the forkserver (``exit_with_parent``), so no node outlives the launcher.
"""

from swarm.nodes.base import exit_with_parent

exit_with_parent()
