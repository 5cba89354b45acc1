"""What the law contract costs: a follower's law through the plug-in path against the
controller it replaced, the same runs in the same process.

    python tools/bench/bench_laws.py [--config configs/exp7.toml] [--rounds 7]

Each round runs the config in-process twice, in turns first: with every follower's
law built as a run builds it (``apf`` through the contract: the registry, the
driver, an ``Observation`` a tick), and with the pre-contract controller
(``FollowerController``: Algorithm 1 called on the tick's poses directly, no
observation). Both must give the same poses bit for bit (checked every round: the
framework's path changes no result). Prints the median wall time of each, the ratio
(contract / direct) with its range over the rounds, and ticks/s. The issue's claim:
the plug-in path within 5 % of the direct one (exp7, ``--law apf``).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from swarm.config import load_config, to_scenario  # noqa: E402
from swarm.model.controllers import FollowerController  # noqa: E402
from swarm.model.runtime import ObservingController  # noqa: E402
from swarm.model.scenario import Scenario  # noqa: E402
from swarm.runner import inprocess  # noqa: E402


def direct_controllers(sc: Scenario, path: list[tuple[float, float]], seed: int
                       ) -> list[ObservingController]:
    """The controllers as they were before the contract: Algorithm 1 on the poses."""
    leader = inprocess.leader_observer(sc, path, seed)
    def policy(robot: str) -> Any:
        command = FollowerController.for_robot(sc, robot).command
        return lambda _tick, _t, _seen, poses: command(poses)

    followers = [ObservingController(sc.faults, robot, policy(robot), seed, sc.noise)
                 for robot in sc.follower_ids + sc.scheduled_join_ids]
    return [leader, *followers]


def timed(sc: Scenario, direct: bool) -> tuple[float, int, np.ndarray]:
    """(wall s, ticks, poses) of one in-process run."""
    original = inprocess.make_controllers
    if direct:
        inprocess.make_controllers = direct_controllers  # type: ignore[assignment]  # the bench's own swap
    try:
        t0 = time.perf_counter()
        out = inprocess.run_in_process(sc, 0)
        wall = time.perf_counter() - t0
    finally:
        inprocess.make_controllers = original  # type: ignore[assignment]  # restored
    return wall, out.ticks, out.trajectory.as_array()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(ROOT / "configs" / "exp7.toml"))
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    cfg = load_config(args.config)
    if any(f.law not in (None, "apf") for f in cfg.followers) or cfg.laws.default != "apf":
        raise SystemExit("bench_laws: the comparison is of apf; give a config whose "
                         "followers run apf")
    sc = to_scenario(cfg)
    walls: dict[str, list[float]] = {"contract": [], "direct": []}
    ratios: list[float] = []
    ticks = 0
    timed(sc, False)  # warm: imports, caches
    for k in range(args.rounds):
        order = ("contract", "direct") if k % 2 == 0 else ("direct", "contract")
        got: dict[str, Any] = {}
        for side in order:
            wall, ticks, poses = timed(sc, side == "direct")
            walls[side].append(wall)
            got[side] = poses
        if not np.array_equal(got["contract"], got["direct"]):
            raise SystemExit("bench_laws: the two paths gave different poses")
        ratios.append(walls["contract"][-1] / walls["direct"][-1])
    table = Table(title=f"{cfg.name}: a follower's law through the contract vs the direct "
                        f"controller, in-process, {args.rounds} rounds (same poses)")
    for col in ("path", "median wall s", "ticks/s"):
        table.add_column(col, justify="right")
    for side in ("direct", "contract"):
        med = statistics.median(walls[side])
        table.add_row(side, f"{med:.3f}", f"{ticks / med:,.0f}")
    Console().print(table)
    Console().print(f"contract / direct: median {statistics.median(ratios):.3f}× "
                    f"(range {min(ratios):.3f}–{max(ratios):.3f})")


if __name__ == "__main__":
    main()
