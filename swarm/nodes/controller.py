"""Leader and follower nodes: on each clock tick, a command from what arrived.

On ``clock`` k (which carries every robot's pose of tick k) a controller
computes its command with the model layer and publishes ``cmd/<robot>`` for k.
It exits on ``event/done`` or when world's liveliness token disappears.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from swarm.bus.codec import cmd_msg, decode
from swarm.bus.session import publisher
from swarm.model.kinematics import Pose
from swarm.model.runtime import ObservingController, follower_observer, leader_observer
from swarm.model.scenario import Scenario, Slot
from swarm.nodes.base import STARTUP_TIMEOUT_S, Node, NodeStopped


def fetch_plan(node: Node, timeout: float = STARTUP_TIMEOUT_S) -> list[tuple[float, float]]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if node.stop_reason is not None:
            raise NodeStopped(node.stop_reason, ok=True)
        for reply in node.session.get(node.keys.plan, timeout=2.0):
            if reply.ok is not None:
                msg = decode(reply.ok.payload.to_bytes())
                return [(float(p[0]), float(p[1])) for p in msg["points"]]
        time.sleep(0.1)
    raise NodeStopped("no planner answered the plan request")


def watch_world(node: Node) -> None:
    """Stop the node when world's token goes (it was seen) or the run is done."""
    seen = [False]

    def on_world(_key: str, alive: bool) -> None:
        if alive:
            seen[0] = True
        elif seen[0]:
            node.stop("world is gone")

    node.on_liveliness(node.keys.alive("world", "*"), on_world)
    node.on_message(node.keys.event("done"), lambda _k, _m: node.stop("done", ok=True))


def control_loop(node: Node, controller: ObservingController,
                 before_loop: Callable[[], None] | None = None) -> None:
    """Answer every clock that holds this robot; ``before_loop`` runs once subscribed
    and announced (a joiner asks world to spawn its robot there)."""
    keys = node.keys
    node.listen_hot(keys.clock)
    watch_world(node)
    pub = publisher(node.session, keys.cmd(node.robot))
    node.announce()
    if before_loop is not None:
        before_loop()
    while True:
        m = node.recv().msg
        if node.robot not in m["poses"]:
            continue  # not in the world yet (a join takes effect from a later tick)
        poses: dict[str, Pose] = {r: (p[0], p[1], p[2]) for r, p in m["poses"].items()}
        tick, t = int(m["tick"]), float(m["t"])
        (v, w), info = controller.step(tick, t, poses)
        pub.put(cmd_msg(tick, t, v, w, info))


def run_leader(node: Node, sc: Scenario, seed: int) -> None:
    """The leader: fetch the plan, then answer every clock."""
    control_loop(node, leader_observer(sc, fetch_plan(node), seed))


def run_follower(node: Node, sc: Scenario, seed: int, slot: Slot | None = None,
                 before_loop: Callable[[], None] | None = None) -> None:
    """A follower of the scenario, of a scheduled join, or (``slot``) one joining by hand."""
    control_loop(node, follower_observer(sc, node.robot, seed, slot), before_loop)
