"""The planner node: answers plan requests with the A* path and publishes it.

The path is published on ``path/leader`` when world announces ``event/start``
(every node is up by then, the recorder included, so the log holds it). In a
recorded run the planner first waits until its session knows of the recorder's
subscription (``wait_for_subscriber``), and only then answers plans: a put that no
subscription known to the session matches is dropped, and the planner is the one
node world does not wait for (seen: a loaded clean clone's exp1 log without its
``path/leader``). The leader announces itself once it has the plan, and world starts
once it has the leader's token, so the path cannot go out before the recorder is known.
For the same reason the planner subscribes to the events before it answers plans.
"""

from __future__ import annotations

import zenoh

from swarm.bus.codec import path_msg
from swarm.bus.messages import Rejected, decode_event
from swarm.bus.session import publisher, wait_for_subscriber
from swarm.model.controllers import plan_for
from swarm.model.scenario import Scenario
from swarm.nodes.base import Inbound, Node


def run_planner(node: Node, sc: Scenario) -> None:
    """Answer plan requests; publish the path when the run starts; end with it."""
    reply = path_msg("leader", plan_for(sc))
    path_pub = publisher(node.session, node.keys.path("leader"))
    if node.recorded:  # before the plan can be had (see the module's docstring)
        wait_for_subscriber(path_pub)

    def on_query(query: zenoh.Query) -> None:
        query.reply(query.key_expr, reply)

    # the events first: a leader that has the plan may be the last token world waits
    # for, and world's event/start must find the planner's subscription at the router
    node.listen_hot(node.keys.event("*"))
    node.queryable(node.keys.plan, on_query)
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
            path_pub.put(reply)
        else:
            return
