"""The planner node: answers plan requests with the A* path and publishes it.

The path is published on ``path/leader`` when world announces ``event/start``
(every node is up by then, the recorder included, so the log holds it).
"""

from __future__ import annotations

import zenoh

from swarm.bus.codec import encode
from swarm.config import Config
from swarm.model.controllers import plan_for
from swarm.nodes.base import Node


def run_planner(node: Node, cfg: Config) -> None:
    path = [list(p) for p in plan_for(cfg)]
    reply = encode({"t": 0.0, "robot": "leader", "points": path})

    def on_query(query: zenoh.Query) -> None:
        query.reply(query.key_expr, reply)

    node.queryable(node.keys.plan, on_query)
    node.listen_hot(node.keys.event("*"))
    node.announce()
    while True:
        kind = node.keys.leaf(node.recv().key)[1]
        if kind == "start":
            node.session.put(node.keys.path("leader"), reply)
        elif kind == "done":
            return
