"""Model-layer benchmark: in-process ticks/s and A* against a plain baseline.

    python tools/bench/bench_model.py

Prints (1) in-process lockstep ticks per second for 1, 4, 16 and 64 followers
(the column scenario of swarm/scenarios.py, 400 ticks each, best of 3), as
ratios against the 1-follower run; (2) A* time on 100×100 and 1000×1000 grids
with a wall that forces a detour, swarm's heapq A* against a dict-open-set A*
written here as the baseline (same moves, same heuristic, min() over a dict),
printed as baseline / swarm. Figures go into docs/benchmarks.md by hand.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import itertools

import numpy as np
from rich.console import Console
from rich.table import Table

from swarm.config import parse_config, to_scenario
from swarm.model.controllers import FollowerController, make_leader, plan_for
from swarm.model.grid import OccupancyGrid, astar_cells
from swarm.model.world import World
from tools.bench.scenarios import column_scenario


def ticks_per_second(n_followers: int, ticks: int = 400, repeats: int = 3) -> float:
    sc = to_scenario(parse_config(column_scenario(n_followers)))
    best = math.inf
    for _ in range(repeats):
        leader = make_leader(sc, plan_for(sc))
        followers = [FollowerController.for_robot(sc, f) for f in sc.follower_ids]
        world = World.from_scenario(sc)
        t0 = time.perf_counter()
        for _ in range(ticks):
            world.check_collisions()
            world.done()
            cmds = {"leader": leader.command(world.poses["leader"])}
            for f in followers:
                cmds[f.robot_id] = f.command(world.poses)
            world.step(cmds)
        best = min(best, time.perf_counter() - t0)
    return ticks / best


def dict_astar(grid: OccupancyGrid, start, goal) -> float:
    """Baseline: textbook A* whose open set is a dict scanned with min()."""
    sq2 = math.sqrt(2)
    gi, gj = goal

    def h(c):
        dx, dy = abs(c[0] - gi), abs(c[1] - gj)
        return dx + dy + (sq2 - 2) * min(dx, dy)

    g = {start: 0.0}
    open_set = {start: h(start)}
    closed = set()
    while open_set:
        cur = min(open_set, key=open_set.__getitem__)
        if cur == goal:
            return g[cur]
        del open_set[cur]
        closed.add(cur)
        i, j = cur
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)):
            n = (i + di, j + dj)
            if n in closed or not grid.is_free(n):
                continue
            if di and dj and not (grid.is_free((i + di, j)) and grid.is_free((i, j + dj))):
                continue
            ng = g[cur] + (sq2 if di and dj else 1.0)
            if ng < g.get(n, math.inf):
                g[n] = ng
                open_set[n] = ng + h(n)
    raise RuntimeError("unreachable")


def wall_grid(size: int) -> tuple[OccupancyGrid, tuple[int, int], tuple[int, int]]:
    """A wall across the middle with a gap at one end: A* must explore a lot."""
    x = size // 2
    obstacles = [[x + 0.5, y + 0.5] for y in range(size - 2)]
    grid = OccupancyGrid.from_bounds([0, 0, size, size], obstacles)
    return grid, (x - size // 4, size // 4), (x + size // 4, size // 4)


def time_call(fn, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    console = Console()
    table = Table(title="in-process lockstep (one process, model layer only)")
    for col in ("followers", "ticks/s", "ratio to 1 follower", "per-robot µs/tick"):
        table.add_column(col, justify="right")
    base = None
    for n in (1, 4, 16, 64):
        tps = ticks_per_second(n)
        base = base or tps
        table.add_row(str(n), f"{tps:,.0f}", f"{tps / base:.3f}",
                      f"{1e6 / tps / (n + 1):.1f}")
    console.print(table)

    table = Table(title="A* (8-connected, wall with a gap), best of repeats")
    for col in ("grid", "swarm heapq A* s", "dict-open-set baseline s", "baseline / swarm",
                "same length"):
        table.add_column(col, justify="right")
    for size, repeats in ((100, 5), (1000, 1)):
        grid, s, g = wall_grid(size)
        ours = time_call(lambda grid=grid, s=s, g=g: astar_cells(grid, s, g), repeats)
        cells = astar_cells(grid, s, g)
        length = sum(math.dist(a, b) for a, b in itertools.pairwise(cells))
        base_len = [0.0]

        def run_base(grid=grid, s=s, g=g, out=base_len):
            out[0] = dict_astar(grid, s, g)
        theirs = time_call(run_base, repeats)
        table.add_row(f"{size}×{size}", f"{ours:.4f}", f"{theirs:.4f}",
                      f"{theirs / ours:.1f}×", str(bool(np.isclose(length, base_len[0]))))
    console.print(table)


if __name__ == "__main__":
    main()
