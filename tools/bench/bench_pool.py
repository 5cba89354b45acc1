"""A pool's step: the batch kernel against each robot alone, by clock size and pool size.

    python tools/bench/bench_pool.py [--followers 32,128,256,1000] [--pool 2,8,16,32,64]

For each N (the column scenario's leader and N followers, in their slots) and each
K, the first K followers' controllers step on the clock of tick 0 as a pool process
gets it (decoded: a PoseTable), both ways: every row in one call of the apf law's
batch kernel, and each robot alone (``swarm.model.batchstep.BatchStepper``). The
figures are thread CPU time per step (ms; the best of ``--rounds`` rounds of
``--steps`` steps, so another process on the machine costs the figure little), the
cost of a robot alone (µs), and which one ``swarm.nodes.pool.batch_pays`` picks (its
constants come from this table). Both ways give the same commands bit for bit
(tests/unit/test_pools.py); only their cost differs.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from swarm.bus.codec import clock_msg  # noqa: E402
from swarm.bus.messages import decode_clock  # noqa: E402
from swarm.config import parse_config, to_scenario  # noqa: E402
from swarm.model.batchstep import BatchStepper  # noqa: E402
from swarm.model.lockstep import Lockstep  # noqa: E402
from swarm.model.runtime import follower_observer  # noqa: E402
from swarm.nodes.pool import batch_pays  # noqa: E402
from tools.bench.scenarios import column_scenario  # noqa: E402


def step_ms(stepper: BatchStepper, poses: object, steps: int, rounds: int) -> float:
    """The best round's thread CPU time per step (ms)."""
    stepper.step(0, 0.0, poses)  # type: ignore[arg-type]  # a PoseTable is a Mapping
    best = float("inf")
    for _ in range(rounds):
        t0 = time.thread_time()
        for k in range(steps):
            stepper.step(k, 0.0, poses)  # type: ignore[arg-type]
        best = min(best, (time.thread_time() - t0) / steps)
    return 1e3 * best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--followers", default="32,128,256,1000")
    ap.add_argument("--pool", default="2,8,16,32,64")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    table = Table(title="a pool's step on a decoded clock (thread CPU, best round)")
    for col in ("clock robots", "pool", "batch ms", "alone ms", "alone µs a robot",
                "batch / alone", "batch_pays"):
        table.add_column(col, justify="right")
    for n in (int(v) for v in args.followers.split(",")):
        sc = to_scenario(parse_config(column_scenario(n, obstacles=False)))
        poses = decode_clock(clock_msg(0, 0.0, dict(Lockstep(sc, 0).world.poses))).poses
        for k in (int(v) for v in args.pool.split(",")):
            if k > n:
                continue
            controllers = [follower_observer(sc, r, 0) for r in sc.follower_ids[:k]]
            batch = step_ms(BatchStepper(controllers, True), poses, args.steps, args.rounds)
            alone = step_ms(BatchStepper(controllers, False), poses, args.steps, args.rounds)
            table.add_row(str(n + 1), str(k), f"{batch:.3f}", f"{alone:.3f}",
                          f"{1e3 * alone / k:.1f}", f"{batch / alone:.2f}",
                          "batch" if batch_pays(k, n + 1) else "alone")
    Console().print(table)


if __name__ == "__main__":
    main()
