"""The planner node: answers plan requests with the A* path and publishes it.

The path is published on ``path/leader`` when world announces ``event/start``
(every node is up by then, the recorder included, so the log holds it).
"""

from __future__ import annotations

import zenoh

from swarm.bus.codec import path_msg
from swarm.bus.messages import Rejected, decode_event
from swarm.model.controllers import plan_for
from swarm.model.scenario import Scenario
from swarm.nodes.base import Inbound, Node


def run_planner(node: Node, sc: Scenario) -> None:
    """Answer plan requests; publish the path when the run starts; end with it."""
    reply = path_msg("leader", plan_for(sc))

    def on_query(query: zenoh.Query) -> None:
        query.reply(query.key_expr, reply)

    node.queryable(node.keys.plan, on_query)
    node.listen_hot(node.keys.event("*"))
    node.announce()
    while True:
        item = node.recv()
        if not isinstance(item, Inbound):
            continue
        kind = node.keys.leaf(item.key)[1]
        if kind not in ("start", "done"):
            continue  # no event the planner acts on (its payload is others' business)
        try:
            decode_event(item.data, kind)
        except Rejected as exc:
            node.reject(exc)
            continue
        if kind == "start":
            node.session.put(node.keys.path("leader"), reply)
        else:
            return
