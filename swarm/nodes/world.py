"""The world node: owns the true poses and the clock; the lockstep's pacemaker.

Tick k: check collisions, publish ``pose/<robot>`` for every robot, then
``clock`` (k, t_k and all poses of tick k); stop with ``event/done`` when the
formation has converged or time is up; otherwise wait until a command for
tick k has arrived from every live controller (a controller whose liveliness
token is gone is skipped and its robot holds still), integrate eq. (1) to
k + 1, and go on.
"""

from __future__ import annotations

import time

import zenoh

from swarm.bus.codec import clock_msg, encode, pose_msg
from swarm.bus.session import publisher
from swarm.config import Config
from swarm.model.runtime import WorldInput
from swarm.model.world import World
from swarm.nodes.base import STARTUP_TIMEOUT_S, Node, NodeStopped

#: After "done", how long world waits for the controllers to leave (s).
DRAIN_S = 3.0
#: The leaf of ``cmd/*`` on which liveliness changes are injected.
LIVE_LEAF = "_live"


class WorldNode:
    def __init__(self, node: Node, cfg: Config, rate: float | None,
                 expect: list[str], seed: int) -> None:
        self.node = node
        self.cfg = cfg
        self.rate = rate
        self.expect = expect  # tokens ("role/robot") that must be up before tick 0
        self.world = World.from_config(cfg)
        self.controllers = set(self.world.poses)  # robots driven by a controller
        self.live: set[str] = set()  # "role/robot" tokens seen alive
        self.cmds: dict[str, tuple[int, float, float]] = {}
        self.input = WorldInput(cfg, list(self.world.poses), seed)
        self.notes: dict[str, dict] = {}
        keys = node.keys
        self.pose_pubs = {r: publisher(node.session, keys.pose(r)) for r in self.world.poses}
        self.clock_pub = publisher(node.session, keys.clock)
        node.listen_hot(keys.cmd("*"))
        live_key = keys.cmd(LIVE_LEAF)
        node.on_liveliness(keys.alive_all, lambda token, alive: node.inject(
            live_key, {"token": "/".join(keys.leaf(token)[1:3]), "alive": alive}))

    def _receive(self) -> None:
        """Handle one message of the hot channel: a command or a liveliness change."""
        item = self.node.recv()
        robot = self.node.keys.leaf(item.key)[1]
        m = item.msg
        if robot == LIVE_LEAF:
            if m["alive"]:
                self.live.add(m["token"])
            elif m["token"] in self.live:
                self.live.discard(m["token"])
                self._event("leave", {"token": m["token"]})
        else:
            self.cmds[robot] = (int(m["tick"]), float(m["v_lin"]), float(m["omega"]))

    def _live_controller(self, robot: str) -> bool:
        role = "leader" if robot == "leader" else "follower"
        return f"{role}/{robot}" in self.live

    def _event(self, kind: str, body: dict) -> None:
        self.node.session.put(self.node.keys.event(kind),
                              encode({"t": self.world.time, "tick": self.world.tick, **body}),
                              express=True, congestion_control=zenoh.CongestionControl.BLOCK)

    # -- lockstep ------------------------------------------------------------
    def run(self) -> None:
        timer = self.node.stop_after(
            STARTUP_TIMEOUT_S, f"timed out after {STARTUP_TIMEOUT_S:.0f} s waiting for "
            + ", ".join(self.expect))
        while not all(tok in self.live for tok in self.expect):
            self._receive()
        timer.cancel()
        self._event("start", {"robots": list(self.world.poses)})
        w = self.world
        max_ticks = round(self.cfg.sim.max_time_s / self.cfg.sim.dt)
        wall0 = time.monotonic()
        completed = False
        while True:
            for event in w.check_collisions():
                self._event("collision", event)
            t = w.time
            for robot, pose in w.poses.items():
                self.pose_pubs[robot].put(pose_msg(w.tick, t, pose, self.notes.get(robot)))
            self.clock_pub.put(clock_msg(w.tick, t, w.poses))
            if w.done():
                completed = True
                break
            if w.tick >= max_ticks:
                break
            received = self._collect_commands(w.tick)
            commands, self.notes, stale_events = self.input.apply(w.tick, t, received)
            for event in stale_events:
                self._event("stale", event)
            w.step(commands)
            if self.rate:
                ahead = w.time / self.rate - (time.monotonic() - wall0)
                if ahead > 0:
                    time.sleep(ahead)
        self._event("done", {
            "completed": completed, "ticks": w.tick, "sim_time_s": w.time,
            "poses": {r: list(p) for r, p in w.poses.items()},
            "collisions": w.collisions, "min_separation_m": w.min_separation,
            "min_obstacle_clearance_m": w.min_clearance,
            "lockstep_wall_s": time.monotonic() - wall0,
        })
        # Let the controllers see "done" and leave before world's own token goes,
        # so none of them mistakes the end of the run for a lost world.
        self.node.stop_after(DRAIN_S, "drained", ok=True)
        try:
            while any(self._live_controller(r) for r in self.controllers):
                self._receive()
        except NodeStopped:
            return

    def _collect_commands(self, tick: int) -> dict[str, tuple[float, float]]:
        def waiting() -> bool:
            return any(self.cmds.get(r, (-1,))[0] != tick
                       for r in self.controllers if self._live_controller(r))
        while waiting():
            if not any(self._live_controller(r) for r in self.controllers):
                raise NodeStopped("every controller is gone")
            self._receive()
        return {r: (c[1], c[2]) for r, c in self.cmds.items()
                if c[0] == tick and self._live_controller(r)}


def run_world(node: Node, cfg: Config, rate: float | None, expect: list[str],
              seed: int) -> None:
    node.announce()
    WorldNode(node, cfg, rate, expect, seed).run()
