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
Its commands of a tick go out as one burst, batched by zenoh, the last one express
(:func:`~swarm.bus.session.burst_publisher`): the same messages in fewer frames.
It declares one token ``alive/follower/<robot>`` per robot and none of its own:
world waits for and parks each robot by its token as before, and when the pool
dies its session's tokens all go, so its robots are parked together (world knows
each pool's robots from the launcher, and the first token to go parks them all).

A robot's injected hang (``[[faults.hangs]]``) blocks the pool's one loop, and so
every robot of the pool (its robots share the process, as they would share a
computer).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from swarm.bus.codec import cmd_msg, state_msgs
from swarm.bus.messages import ClockMsg
from swarm.bus.session import burst_publisher, publisher, put_express, wait_for_subscriber
from swarm.model.batchstep import BatchStepper
from swarm.model.controllers import Command
from swarm.model.kinematics import Pose
from swarm.model.runtime import ObservingController, follower_observer
from swarm.model.scenario import LawSpec, Scenario
from swarm.nodes.base import Node
from swarm.nodes.controller import Answer, clock_loop

#: What stepping a follower alone costs, about (µs of CPU): a part of its own and a part
#: per robot of the clock (its scan of them); and what one call of the batch kernel
#: costs, a part per call (its arrays, the cell keys of the whole clock) and per row.
#: From tools/bench/bench_pool.py (docs/benchmarks.md): alone 8-12 µs a robot on a
#: clock of 33 robots, 67-99 µs on one of 1,001; the kernel 0.3-0.6 ms a call. The
#: commands are the same either way, bit for bit; only the cost differs.
ALONE_US, ALONE_US_PER_ROBOT = 7.0, 0.06
BATCH_US, BATCH_US_PER_ROW = 300.0, 4.0

#: One robot's command of a tick and what its link and law did (for the log).
Step = tuple[str, Command, dict[str, Any]]


def batch_pays(robots: int, clock_robots: int) -> bool:
    """Whether ``robots`` followers of a batch law cost less in one kernel call than
    each alone, on a clock of ``clock_robots``."""
    alone = robots * (ALONE_US + ALONE_US_PER_ROBOT * clock_robots)
    return alone > BATCH_US + BATCH_US_PER_ROW * robots


def run_pool(node: Node, sc: Scenario, seed: int, robots: Sequence[str],
             hangs: Sequence[tuple[float, float]] = (), law: LawSpec | None = None) -> None:
    """Drive ``robots`` (followers of ``sc`` or of its scheduled joins; each with
    ``law`` instead of its own if given) until the run ends; ``hangs``: the pool's
    (at sim s, for wall s)."""
    controllers = [follower_observer(sc, robot, seed, law=law) for robot in robots]
    step = pool_step(controllers)
    every = sc.snapshot_every_ticks

    def answer_with() -> Answer:
        pubs = {robot: burst_publisher(node.session, node.keys.cmd(robot)) for robot in robots}
        keys = {robot: node.keys.cmd(robot) for robot in robots}
        states = {robot: publisher(node.session, node.keys.state(robot))
                  for robot in robots} if every else {}
        if node.recorded:  # before the tokens: world waits for them
            for state_pub in states.values():
                wait_for_subscriber(state_pub)

        def answer(clock: ClockMsg) -> None:
            tick, t = clock.tick, clock.t
            if states and tick % every == 0:  # each robot's state before the tick's step
                for c in controllers:
                    if c.robot in clock.poses:
                        for data in state_msgs(tick, t, c.snapshot()):
                            states[c.robot].put(data)
            steps = step(tick, t, clock.poses)
            for robot, (v, w), info in steps[:-1]:
                pubs[robot].put(cmd_msg(tick, t, v, w, info))
            if steps:  # the last one express: it sends the batch of them all at once
                robot, (v, w), info = steps[-1]
                put_express(node.session, keys[robot], cmd_msg(tick, t, v, w, info))
        return answer

    clock_loop(node, [("follower", robot) for robot in robots], answer_with, hangs=hangs)


def pool_step(controllers: Sequence[ObservingController]
              ) -> Callable[[int, float, Mapping[str, Pose]], list[Step]]:
    """``step(tick, t, poses)``: every command of the tick from world's ``poses`` (the
    controllers' robots that are in them, in the controllers' order), a batch law's
    robots in one call when that pays on a clock of that many robots
    (:func:`batch_pays`), else each alone."""
    batched, alone = BatchStepper(controllers, True), BatchStepper(controllers, False)
    count = len(controllers)

    def step(tick: int, t: float, poses: Mapping[str, Pose]) -> list[Step]:
        stepper = batched if batch_pays(count, len(poses)) else alone
        steps = stepper.step(tick, t, poses)
        return [(robot, steps.commands[robot], info)
                for robot, info in zip(steps.robots, steps.infos, strict=True)]
    return step
