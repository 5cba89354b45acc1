"""A pool: one process, one session, driving several followers of the run.

``swarm up --robots-per-process K`` runs the followers as pools of K robots each
(:mod:`swarm.runner.pools`). A pool subscribes to the clock once, holds one
:class:`~swarm.model.runtime.ObservingController` per robot (its own
``world-><robot>`` link, sensor noise and law, as in a process of its own: every
draw is hashed from (seed, link, seq), so it is the same wherever it is computed),
steps them together (:class:`~swarm.model.batchstep.BatchStepper`: a batch law's
robots in one call, the others robot by robot; every row what the robot would
command alone, bit for bit) and puts each robot's command on its own
``cmd/<robot>``, so world and the log see the messages K processes would have put.
It declares one token ``alive/follower/<robot>`` per robot and none of its own:
world waits for and parks each robot by its token as before, and when the pool
dies its session's tokens all go, so its robots are parked together.

A robot's injected hang (``[[faults.hangs]]``) blocks the pool's one loop, and so
every robot of the pool (its robots share the process, as they would share a
computer).
"""

from __future__ import annotations

from collections.abc import Sequence

from swarm.bus.codec import cmd_msg
from swarm.bus.messages import ClockMsg
from swarm.bus.session import publisher
from swarm.model.batchstep import BatchStepper
from swarm.model.runtime import follower_observer
from swarm.model.scenario import LawSpec, Scenario
from swarm.nodes.base import Node
from swarm.nodes.controller import Answer, clock_loop

#: A pool of fewer robots steps them robot by robot: the batch kernel's fixed cost
#: per call (its arrays, the neighbour grid over the whole clock) is more than what it
#: saves on a few rows (measured: docs/benchmarks.md, bench_pool). The commands are
#: the same either way, bit for bit.
BATCH_FROM_ROBOTS = 8


def run_pool(node: Node, sc: Scenario, seed: int, robots: Sequence[str],
             hangs: Sequence[tuple[float, float]] = (), law: LawSpec | None = None,
             batch: bool | None = None) -> None:
    """Drive ``robots`` (followers of ``sc`` or of its scheduled joins; each with
    ``law`` instead of its own if given) until the run ends; ``hangs``: the pool's
    (at sim s, for wall s); ``batch``: step a batch law's robots at once (None: when
    the pool has at least :data:`BATCH_FROM_ROBOTS`)."""
    controllers = [follower_observer(sc, robot, seed, law=law) for robot in robots]
    batch = len(robots) >= BATCH_FROM_ROBOTS if batch is None else batch
    stepper = BatchStepper(controllers, batch)

    def answer_with() -> Answer:
        pubs = {robot: publisher(node.session, node.keys.cmd(robot)) for robot in robots}

        def answer(clock: ClockMsg) -> None:
            tick, t = clock.tick, clock.t
            for robot, (v, w), info in stepper.step(tick, t, clock.poses):
                pubs[robot].put(cmd_msg(tick, t, v, w, info))
        return answer

    clock_loop(node, [("follower", robot) for robot in robots], answer_with, hangs=hangs)
