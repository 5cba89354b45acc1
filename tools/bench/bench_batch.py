"""The followers' batch against every follower alone, in one process, same run.

    python tools/bench/bench_batch.py [--followers 8,16,32,48,64,1000] [--sim-s 10]
        [--rounds 5]

For each N, the grid scenario (``swarm scenario grid --followers N``) run in this
process for ``--sim-s`` simulated seconds, alternately with the followers stepped
in one batch a tick (every size: the threshold set to 1) and robot by robot, as a
distributed run steps them (``run_in_process(batch=False)``; world's own arrays are
the same both ways). Prints the CPU time per tick of each (median over ``--rounds``)
and alone / batch: the median of the rounds' ratios and their range; above 1× the
batch is the faster. Every round checks that both ways end on the same poses, bit
for bit. Where the ratio crosses 1 is ``BATCH_FROM_FOLLOWERS``
(``swarm/model/batchstep.py``).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from swarm.config import parse_config, to_scenario  # noqa: E402
from swarm.model import batchstep  # noqa: E402
from swarm.runner.inprocess import run_in_process  # noqa: E402
from swarm.runner.scenarios import grid_scenario  # noqa: E402


def cpu_of(sc: object, batch: bool) -> tuple[float, int, list[tuple[float, ...]]]:
    """(CPU s, ticks, final poses) of one in-process run."""
    start = time.process_time()
    out = run_in_process(sc, 0, keep_trajectory=False, batch=batch)  # type: ignore[arg-type]
    return time.process_time() - start, out.ticks, list(out.world.poses.values())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--followers", default="8,16,32,48,64,1000")
    ap.add_argument("--sim-s", type=float, default=10.0)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    batchstep.BATCH_FROM_FOLLOWERS = 1  # a batch of every size, to find where it pays
    print("| followers | ticks | batch ms/tick | alone ms/tick | alone / batch |")
    print("|---:|---:|---:|---:|---:|")
    for n in (int(v) for v in args.followers.split(",")):
        sc = dataclasses.replace(to_scenario(parse_config(grid_scenario(n))),
                                 max_time_s=args.sim_s)
        cpu: dict[bool, list[float]] = {True: [], False: []}
        ticks = 0
        for k in range(args.rounds):
            poses = {}
            for batch in ((True, False) if k % 2 == 0 else (False, True)):
                took, ticks, poses[batch] = cpu_of(sc, batch)
                cpu[batch].append(took)
            if poses[True] != poses[False]:
                raise SystemExit(f"{n} followers: the batch ended elsewhere than alone")
        ratios = [a / b for a, b in zip(cpu[False], cpu[True], strict=True)]
        print(f"| {n:,} | {ticks} | {1e3 * statistics.median(cpu[True]) / ticks:.2f} | "
              f"{1e3 * statistics.median(cpu[False]) / ticks:.2f} | "
              f"{statistics.median(ratios):.2f}× ({min(ratios):.2f}–{max(ratios):.2f}) |")


if __name__ == "__main__":
    main()
