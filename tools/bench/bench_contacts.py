"""World's contact check: the Verlet list against a neighbour-grid search each tick.

    python tools/bench/bench_contacts.py [--followers 64,256,1000] [--sim-s 10]

For each N, the generated grid scenario (followers start scattered, form up and
pass two pillars) runs in this process for ``--sim-s`` simulated seconds, and
the poses world checks each tick are kept. Then both checks go over the same
ticks in the same run: :class:`~swarm.model.contact_list.ContactList` (world's)
and :func:`~swarm.model.collision.robot_contacts` (the grid search every tick,
world's check before the list). Prints µs per tick of each, the ratio, how often
the list was made, and that both found the same contacts and running minimum.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from swarm.config import parse_config, to_scenario  # noqa: E402
from swarm.model.collision import robot_contacts  # noqa: E402
from swarm.model.contact_list import ContactList  # noqa: E402
from swarm.run.inprocess import run_in_process  # noqa: E402
from swarm.run.scenarios import grid_scenario  # noqa: E402

Tick = tuple[dict[str, tuple[float, ...]], float, float]  # poses, radius, bound


def ticks_of_a_run(n: int, sim_s: float) -> list[Tick]:
    """What world's contact check was handed in each tick of an in-process run."""
    sc = dataclasses.replace(to_scenario(parse_config(grid_scenario(n))), max_time_s=sim_s)
    seen: list[Tick] = []
    real = ContactList.contacts

    def keep(self: ContactList, poses: dict[str, tuple[float, ...]], radius: float,
             below_m: float) -> tuple[list[tuple[str, str]], float]:
        seen.append((dict(poses), radius, below_m))
        return real(self, poses, radius, below_m)

    ContactList.contacts = keep  # type: ignore[method-assign]
    try:
        run_in_process(sc, 0, keep_trajectory=False)
    finally:
        ContactList.contacts = real  # type: ignore[method-assign]
    return seen


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--followers", default="64,256,1000")
    ap.add_argument("--sim-s", type=float, default=10.0)
    args = ap.parse_args()
    table = Table(title=f"world's contact check, grid scenario, {args.sim_s:g} s simulated "
                        "(the same ticks both ways)")
    for col in ("followers", "ticks", "grid search µs/tick", "list µs/tick", "speed-up",
                "lists made", "same results"):
        table.add_column(col, justify="right")
    console = Console()
    for n in (int(v) for v in args.followers.split(",")):
        with console.status(f"{n} followers: running the scenario"):
            ticks = ticks_of_a_run(n, args.sim_s)
        t0 = time.perf_counter()
        grid = [robot_contacts(p, r, b) for p, r, b in ticks]
        t1 = time.perf_counter()
        contact_list = ContactList()
        listed = [contact_list.contacts(p, r, b) for p, r, b in ticks]
        t2 = time.perf_counter()
        same = all(sorted(g[0]) == sorted(c[0]) and min(b, g[1]) == min(b, c[1])
                   for g, c, (_, _, b) in zip(grid, listed, ticks, strict=True))
        per_tick = 1e6 / max(len(ticks), 1)
        table.add_row(str(n), str(len(ticks)), f"{(t1 - t0) * per_tick:,.0f}",
                      f"{(t2 - t1) * per_tick:,.0f}",
                      f"{(t1 - t0) / max(t2 - t1, math.ulp(1.0)):.2f}×",
                      str(contact_list.rebuilds), "yes" if same else "NO")
    console.print(table)


if __name__ == "__main__":
    main()
