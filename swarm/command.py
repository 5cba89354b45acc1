"""The ``swarm`` console script: the command line, after what must start first.

A distributed ``swarm up`` starts the forkserver of its nodes before anything
else is imported (:mod:`swarm.runner.nodeserver` imports nothing of swarm's): the
forkserver's imports of the node code then run beside the command line's own,
instead of after them.
"""

from __future__ import annotations

import sys


def main() -> None:
    """Start the nodes' forkserver if this is a distributed ``swarm up``, then run
    :func:`swarm.cli.entry` (which never returns)."""
    from swarm.runner.nodeserver import start_node_server, wanted
    if wanted(sys.argv[1:]):
        start_node_server()
    from swarm.cli import entry
    entry()
