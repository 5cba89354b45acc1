"""World's contact check: its lists kept from tick to tick against searching afresh.

    python tools/bench/bench_contacts.py [--followers 16,64,256,1000] [--sim-s 10]

For each N, the generated grid scenario (followers start scattered, form up and
pass two pillars) runs in this process for ``--sim-s`` simulated seconds, and
what world's contact check is handed each tick is kept. Then both ways go over
the same ticks in the same run: robot–robot, world's
:class:`~swarm.model.contact_list.ContactList` against
:func:`~swarm.model.collision.robot_contacts` (the neighbour-grid search every
tick); robot–obstacle, world's :class:`~swarm.model.contact_list.ClearanceList`
against :func:`~swarm.model.collision.obstacle_gaps` (every robot measured every
tick). Prints µs per tick of each (pairs: grid search, list; cells: every robot,
list), the gains, how often the pair list was made, and that both ways found the
same.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from swarm.config import parse_config, to_scenario  # noqa: E402
from swarm.model.collision import obstacle_gaps, robot_contacts  # noqa: E402
from swarm.model.contact_list import ClearanceList, ContactList  # noqa: E402
from swarm.model.world import World  # noqa: E402
from swarm.runner.inprocess import run_in_process  # noqa: E402
from swarm.runner.scenarios import grid_scenario  # noqa: E402

#: What world's check is handed in a tick: poses, radius, the two running minima.
Tick = tuple[dict[str, Any], float, float, float]


def ticks_of_a_run(n: int, sim_s: float) -> tuple[list[Tick], Any]:
    """What world's contact check was handed each tick of an in-process run, and the
    obstacle cells."""
    sc = dataclasses.replace(to_scenario(parse_config(grid_scenario(n))), max_time_s=sim_s)
    seen: list[Tick] = []
    cells: list[Any] = []
    real = World.check_collisions

    def keep(self: World) -> list[dict[str, Any]]:
        seen.append((dict(self.poses), self.radius, self.min_separation, self.min_clearance))
        cells[:] = [self.obstacles]
        return real(self)

    World.check_collisions = keep  # type: ignore[method-assign]
    try:
        run_in_process(sc, 0, keep_trajectory=False)
    finally:
        World.check_collisions = real  # type: ignore[method-assign]
    return seen, cells[0]


def timed(check: Callable[[Tick], Any], ticks: list[Tick]) -> tuple[list[Any], float]:
    """``check`` of each tick, in order, and µs per tick."""
    t0 = time.perf_counter()
    out = [check(t) for t in ticks]
    return out, (time.perf_counter() - t0) * 1e6 / max(len(ticks), 1)


def compare(ticks: list[Tick], cells: Any) -> list[str]:
    """Both ways over ``ticks``: the table's cells after the tick count."""
    pairs, listed = ContactList(), ClearanceList()
    grid, t_grid = timed(lambda t: robot_contacts(t[0], t[1], t[2]), ticks)
    kept, t_kept = timed(lambda t: pairs.contacts(t[0], t[1], t[2]), ticks)
    every, t_every = timed(lambda t: obstacle_gaps(t[0], cells, t[1], t[3]), ticks)
    gaps, t_gaps = timed(lambda t: listed.gaps(t[0], cells, t[1], t[3]), ticks)
    same = all(sorted(g[0]) == sorted(k[0]) and min(t[2], g[1]) == min(t[2], k[1])
               for g, k, t in zip(grid, kept, ticks, strict=True)) and every == gaps
    return [f"{t_grid:,.0f}", f"{t_kept:,.0f}", f"{t_grid / t_kept:.2f}×", str(pairs.rebuilds),
            f"{t_every:,.0f}",
            f"{t_gaps:,.0f}", f"{t_every / t_gaps:.2f}×", "yes" if same else "NO"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--followers", default="16,64,256,1000")
    ap.add_argument("--sim-s", type=float, default=10.0)
    args = ap.parse_args()
    table = Table(title=f"world's contact check, grid scenario, {args.sim_s:g} s simulated "
                        "(the same ticks both ways; µs per tick)")
    for col in ("followers", "ticks", "pairs, grid", "pairs, list", "gain", "lists made",
                "cells, all", "cells, list", "gain ", "same"):
        table.add_column(col, justify="right")
    console = Console()
    for n in (int(v) for v in args.followers.split(",")):
        with console.status(f"{n} followers: running the scenario"):
            ticks, cells = ticks_of_a_run(n, args.sim_s)
        table.add_row(str(n), str(len(ticks)), *compare(ticks, cells))
    console.print(table)


if __name__ == "__main__":
    main()
