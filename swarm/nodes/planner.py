"""The planner node: answers plan requests with the A* path and publishes it."""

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

    node._declared.append(node.session.declare_queryable(node.keys.plan, on_query))
    node.listen_hot(node.keys.event("done"))
    node.announce()
    node.session.put(node.keys.path("leader"), reply)
    node.recv()  # the run is done
