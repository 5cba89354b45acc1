"""Leader and follower nodes: on each clock tick, a command from what arrived.

On ``clock`` k (which carries every robot's pose of tick k) a controller
computes its command with the model layer and publishes ``cmd/<robot>`` for k.
It exits once it has handled the clock of the tick that ``lockstep/end`` names
(so every run logs the same messages, however the two subscriptions' deliveries
interleave), or when world's liveliness token disappears. It listens for that
small message, not for ``event/done``: the lockstep's direct links may be
low-latency ones, which carry no message beyond a size the done event can pass.
Every payload is decoded by :mod:`swarm.bus.messages`; a refused one is counted and dropped. After
the first clock, a clock is taken only if it is the next tick: a forged clock far
ahead cannot make the controller ignore world's.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from swarm.bus.codec import cmd_msg, state_msgs
from swarm.bus.messages import (
    MAX_TICK,
    ClockMsg,
    Rejected,
    Restore,
    decode_clock,
    decode_end,
    decode_plan_reply,
    decode_restore,
)
from swarm.bus.session import publisher, wait_for_subscriber
from swarm.model.runtime import ObservingController, follower_observer, leader_observer
from swarm.model.scenario import LawSpec, Scenario, Slot
from swarm.model.snapshot import SnapshotError
from swarm.nodes.base import STARTUP_TIMEOUT_S, Local, Node, NodeStopped


def fetch_plan(node: Node, timeout: float = STARTUP_TIMEOUT_S) -> list[tuple[float, float]]:
    """The planner's A* waypoints (m), asked until one valid reply comes."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if node.stop_reason is not None:
            raise NodeStopped(node.stop_reason, ok=True)
        for reply in node.session.get(node.keys.plan, timeout=2.0):
            if reply.ok is not None:
                try:
                    return list(decode_plan_reply(reply.ok.payload.to_bytes()).points)
                except Rejected as exc:
                    node.reject(exc)
        time.sleep(0.1)
    raise NodeStopped("no planner answered the plan request")


#: How long a controller that lost its router waits for its session to come back (s).
RECONNECT_S = 10.0
#: How long world's token must stay gone, while this node has its router, before the
#: node believes world is gone (s): a session that has just reconnected sees world's
#: token go and come back.
WORLD_GONE_S = 1.0


def watch_world(node: Node) -> None:
    """Stop the node when world's token goes (it was seen) and stays gone; tell the
    loop the tick the run ended at when world announces it (``lockstep/end``).

    World's token going means world is gone only if it stays gone: WORLD_GONE_S
    while this node has its router, RECONNECT_S if it lost the router itself (a
    frozen process whose lease ran out, a cut link: every token seems to go then).
    When world's token is back, the loop is told (``Local("reconnected")``). A node
    that never sees world's token gives up (:meth:`Node.give_up_without_world`).
    """
    seen, present, epoch = [False], [False], [0]  # epoch: changes of world's token

    def decide(went: int) -> None:
        if epoch[0] == went:  # no change since it went
            node.stop("world is gone" if node.session.info.routers_zid()
                      else "lost the router", ok=False)

    def on_world(_key: str, alive: bool) -> None:
        epoch[0] += 1
        if alive:
            if seen[0] and not present[0]:
                node.wake(Local("reconnected"))
            seen[0] = present[0] = True
            return
        present[0] = False
        if not seen[0]:
            return
        wait_s = WORLD_GONE_S if node.session.info.routers_zid() else RECONNECT_S
        if wait_s == RECONNECT_S:
            print(f"swarm node {node.name}: cut off from the router; waiting "
                  f"{RECONNECT_S:g} s for it", file=sys.stderr, flush=True)
        timer = threading.Timer(wait_s, decide, args=(epoch[0],))
        timer.daemon = True
        timer.start()

    def on_end(_key: str, data: bytes) -> None:
        try:
            end = decode_end(data)
        except Rejected as exc:
            node.reject(exc)
            return
        node.wake(Local("done", end.tick))

    node.on_liveliness(node.keys.alive("world", "*"), on_world)
    node.on_message(node.keys.end, on_end)
    node.give_up_without_world(lambda: seen[0])


#: What a controller loop does with each clock it takes (a decoded ``clock``): compute
#: its robots' commands and put them.
Answer = Callable[[ClockMsg], None]


def control_loop(node: Node, controller: ObservingController,
                 before_loop: Callable[[], None] | None = None,
                 hangs: Sequence[tuple[float, float]] = (), snapshot_every: int = 0) -> None:
    """Answer every clock that holds this robot; ``before_loop`` runs once subscribed,
    before the node announces itself (a joiner asks world to spawn its robot there:
    a joiner world refuses must never have shown the token of a robot that is
    driven, whose leaving would park that robot); ``hangs``: (at sim s, for wall s)
    when the loop blocks, an injected fault (``[[faults.hangs]]``). On a clock whose
    tick is a multiple of ``snapshot_every`` (0: none) its state before it handles
    that clock goes out on ``state/<robot>`` first (the log's snapshot)."""
    def answer_with() -> Answer:
        pub = publisher(node.session, node.keys.cmd(node.robot))
        state_pub = publisher(node.session, node.keys.state(node.robot)) \
            if snapshot_every else None
        if state_pub is not None and node.recorded:  # before the token: world waits for it
            wait_for_subscriber(state_pub)
        robot, step = node.robot, controller.step

        def answer(clock: ClockMsg) -> None:
            if robot not in clock.poses:
                return  # not in the world yet (a join takes effect from a later tick)
            if state_pub is not None and clock.tick % snapshot_every == 0:
                for data in state_msgs(clock.tick, clock.t, controller.snapshot()):
                    state_pub.put(data)
            (v, w), info = step(clock.tick, clock.t, clock.poses)
            pub.put(cmd_msg(clock.tick, clock.t, v, w, info))
        return answer

    clock_loop(node, [(node.role, node.robot)], answer_with, before_loop, hangs)


def clock_loop(node: Node, tokens: Sequence[tuple[str, str]],
               answer_with: Callable[[], Answer],
               before_loop: Callable[[], None] | None = None,
               hangs: Sequence[tuple[float, float]] = ()) -> None:
    """The loop of a controller process: subscribe to the clock and world's end, make
    the answer (``answer_with``: its publishers are declared there, once subscribed),
    run ``before_loop``, declare ``tokens`` (``(role, robot)``: the robots it drives),
    then hand every clock it takes to the answer until the run ends; ``hangs`` as in
    :func:`control_loop` (the whole loop blocks)."""
    hangs = sorted(hangs)
    keys = node.keys
    node.listen_hot(keys.clock)
    watch_world(node)
    answer = answer_with()
    if before_loop is not None:
        before_loop()
    for role, robot in tokens:
        node.announce_as(role, robot)
    # The first clock may be any tick; then each must be the next one (a forged clock
    # far ahead cannot make the loop ignore world's), except while catching up: once
    # world's token has come back after this node lost it, world went on without us,
    # and any later tick is taken until one beyond the next is (the newest). Until
    # then the loop may still be working off clocks queued before the loss (a thawed
    # process): widening for one clock only left it refusing every clock for good.
    window, catching_up = (0, MAX_TICK), False
    last, end = -1, MAX_TICK + 1  # the last clock handled; the run's final tick, once known
    while True:
        if last >= end:
            # world's last clock is answered too, so every run logs the same messages
            raise NodeStopped("done", ok=True)
        item = node.recv()
        if isinstance(item, Local):
            if item.kind == "done":
                end = item.body
            elif item.kind == "reconnected":
                catching_up, window = True, (last + 1, MAX_TICK)
            continue
        try:
            clock = decode_clock(item.data, tick_window=window)
        except Rejected as exc:
            node.reject(exc)
            continue
        if "leader" not in clock.poses:  # world's always holds it; the laws need it
            node.reject(Rejected("clock", "ids", "no leader among them"))
            continue
        catching_up = catching_up and clock.tick == last + 1
        window = (clock.tick + 1, MAX_TICK if catching_up else clock.tick + 1)
        last, node.sim_t = clock.tick, clock.t
        while hangs and clock.t >= hangs[0][0]:
            time.sleep(hangs[0][1])  # the fault: this loop hangs, the session stays up
            hangs = hangs[1:]
        answer(clock)


def read_restore(path: str, robot: str) -> Restore:
    """This controller's part of a fork's snapshot (the launcher's file); a
    :class:`NodeStopped` naming the file if it cannot be read."""
    try:
        return decode_restore(Path(path).read_bytes(), robot)
    except (OSError, Rejected) as exc:
        raise NodeStopped(f"{path}: {exc}") from None


def restored(controller: ObservingController, snapshot: Restore, path: str
             ) -> ObservingController:
    """``controller`` restored from ``snapshot`` (read from ``path``)."""
    try:
        controller.restore(snapshot.state.state, snapshot.clocks.__getitem__,
                           snapshot.state.tick)
    except SnapshotError as exc:
        raise NodeStopped(f"{path}: {exc}") from None
    return controller


def run_leader(node: Node, sc: Scenario, seed: int,
               hangs: Sequence[tuple[float, float]] = (), restore: str | None = None) -> None:
    """The leader: fetch the plan, then answer every clock (a fork's leader: restored
    from its snapshot, which holds the path it follows)."""
    if restore is None:
        control_loop(node, leader_observer(sc, fetch_plan(node), seed), hangs=hangs,
                     snapshot_every=sc.snapshot_every_ticks)
        return
    snapshot = read_restore(restore, "leader")
    policy = snapshot.state.state.get("policy")
    waypoints = policy.get("waypoints") if isinstance(policy, dict) else None
    if not isinstance(waypoints, tuple) or not waypoints:
        raise NodeStopped(f"{restore}: state.policy.waypoints: missing")
    try:  # the restore checks each one (it raises on a bad one)
        path = [(float(p[0]), float(p[1])) for p in waypoints]
    except (TypeError, ValueError, IndexError):
        raise NodeStopped(f"{restore}: state.policy.waypoints: not [x, y] pairs") from None
    leader = restored(leader_observer(sc, path, seed), snapshot, restore)
    control_loop(node, leader, hangs=hangs, snapshot_every=sc.snapshot_every_ticks)


def run_follower(node: Node, sc: Scenario, seed: int, slot: Slot | None = None,
                 before_loop: Callable[[], None] | None = None,
                 hangs: Sequence[tuple[float, float]] = (), law: LawSpec | None = None,
                 restore: str | None = None) -> None:
    """A follower of the scenario, of a scheduled join, or (``slot``) one joining by hand;
    ``law`` instead of the scenario's for it; ``restore``: a fork's, from its snapshot."""
    controller = follower_observer(sc, node.robot, seed, slot, law)
    if restore is not None:
        controller = restored(controller, read_restore(restore, node.robot), restore)
    control_loop(node, controller, before_loop, hangs, sc.snapshot_every_ticks)
