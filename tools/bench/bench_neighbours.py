"""In-process cost of a tick, neighbour search against all pairs.

    python tools/bench/bench_neighbours.py [--followers 16,64,256,1000] [--ticks 60]

For each N, the column scenario (leader + N followers in their slots): ``ticks``
ticks of the lockstep's work, the leader's and every follower's command and
world's collision check and step, once as the project runs them
(``FollowerController`` on its neighbour grid, world's contact list) and once
with every pair (the same Algorithm 1 over all other robots,
``robot_contacts_all_pairs``), in the same run; ticks/s of both and the ratio.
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

from swarm.config import parse_config, to_scenario  # noqa: E402
from swarm.model import collision  # noqa: E402
from swarm.model.apf import apf_command  # noqa: E402
from swarm.model.controllers import FollowerController, make_leader, plan_for  # noqa: E402
from swarm.model.world import World  # noqa: E402
from tools.bench.scenarios import column_scenario  # noqa: E402


class AllPairs:
    """World's contact check by looking at every pair, every tick."""

    def contacts(self, poses: dict[str, tuple[float, ...]], radius: float,
                 below_m: float) -> tuple[list[tuple[str, str]], float]:
        return collision.robot_contacts_all_pairs(poses, radius)


def ticks_per_s(n: int, ticks: int, all_pairs: bool) -> float:
    sc = to_scenario(parse_config(column_scenario(n, obstacles=False)))
    leader = make_leader(sc, plan_for(sc))
    followers = [FollowerController.for_robot(sc, f) for f in sc.follower_ids]
    world = World.from_scenario(sc)
    if all_pairs:
        world.contact_list = AllPairs()  # type: ignore[assignment]
    t0 = time.perf_counter()
    for _ in range(ticks):
        world.check_collisions()
        poses = dict(world.poses)
        cmds = {"leader": leader.command(poses["leader"])}
        for f in followers:
            if all_pairs:
                me, lead = poses[f.robot_id], poses["leader"]
                others = [p for r, p in poses.items() if r != f.robot_id]
                cmds[f.robot_id] = apf_command(me, f.slot(lead), f.obstacles, others,
                                               f.params, lead[2])
            else:
                cmds[f.robot_id] = f.command(poses)
        world.step(cmds)
    elapsed = time.perf_counter() - t0
    return ticks / elapsed


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--followers", default="16,64,256,1000")
    ap.add_argument("--ticks", type=int, default=60)
    args = ap.parse_args()
    table = Table(title="in-process ticks/s: neighbour grid vs all pairs (same run)")
    for col in ("followers", "all pairs", "grid", "speed-up"):
        table.add_column(col, justify="right")
    for n in (int(v) for v in args.followers.split(",")):
        ticks = max(10, args.ticks * 64 // max(n, 64))
        plain = ticks_per_s(n, ticks, all_pairs=True)
        grid = ticks_per_s(n, ticks, all_pairs=False)
        table.add_row(str(n), f"{plain:.1f}", f"{grid:.1f}", f"{grid / plain:.2f}×")
    Console().print(table)


if __name__ == "__main__":
    main()
