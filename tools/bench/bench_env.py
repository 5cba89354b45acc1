"""The RL environment's speed: environment steps/s against the in-process run's ticks/s.

    python tools/bench/bench_env.py [--followers 4,64] [--steps 1000] [--repeat 3]

For each N (4: configs/exp7.toml; any other: the grid scenario of
``swarm scenario grid --followers N``), in the same run, each round:

- **run, apf**: ``run_in_process`` of the config, its default law, for ``--steps`` ticks;
- **run, policy**: the same with every follower's law the example's scripted policy
  (``--law examples.rl_policy:Policy``: the observation vector, then the policy);
- **env, policy**: ``swarm.env.parallel_env`` stepped with that policy on the vectors
  it returns, truncated at ``--steps`` (the same work as "run, policy", plus
  PettingZoo's dicts, the rewards and the infos);
- **env, constant**: stepped with a constant action, (0, 0) (the env alone).

Prints ticks or steps per second (the median of the rounds), and the env's cost
over the run of the same policy: wall per step over wall per tick, the median of
the rounds' ratios and their range. The target (issue 33): at least 2,000 env
steps/s at 4 followers on 2 cores.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from examples.rl_policy import steer  # noqa: E402
from swarm.config import Config, load_config, parse_config, to_scenario, with_law  # noqa: E402
from swarm.env import parallel_env  # noqa: E402
from swarm.runner.inprocess import run_in_process  # noqa: E402
from swarm.runner.scenarios import grid_scenario  # noqa: E402

POLICY = "examples.rl_policy:Policy"


def config_of(n: int) -> Config:
    if n == 4:
        return load_config(ROOT / "configs" / "exp7.toml")
    return parse_config(grid_scenario(n), f"grid {n}")


def run_rate(cfg: Config, steps: int) -> float:
    """Ticks/s of the in-process run of ``cfg`` for ``steps`` ticks (no log)."""
    sc = to_scenario(cfg)
    sc = dataclasses.replace(sc, max_time_s=steps * sc.dt_s)
    t0 = time.perf_counter()
    out = run_in_process(sc, cfg.sim.seed, keep_trajectory=False)
    return out.ticks / (time.perf_counter() - t0)


def env_rate(cfg: Config, steps: int, act: Callable[[np.ndarray], object]) -> tuple[float, int]:
    """(steps/s of an episode of ``steps`` steps with ``act`` for every agent, the agents
    still live at its end)."""
    env = parallel_env(cfg, max_time_s=steps * cfg.sim.dt)
    t0 = time.perf_counter()
    obs, _ = env.reset(seed=cfg.sim.seed)
    done = 0
    left = len(env.agents)
    while env.agents:
        left = len(env.agents)
        obs, *_ = env.step({a: act(obs[a]) for a in env.agents})
        done += 1
    return done / (time.perf_counter() - t0), left


def spread(ratios: list[float]) -> str:
    cell = f"{statistics.median(ratios):.2f}×"
    return cell if len(ratios) == 1 else f"{cell} ({min(ratios):.2f}–{max(ratios):.2f})"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--followers", default="4,64")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    table = Table(title=f"env steps/s against in-process ticks/s, {args.steps} steps, "
                        f"median of {args.repeat}")
    for col in ("followers", "run, apf", "run, policy", "env, policy", "env, constant",
                "env / run, policy", "agents left"):
        table.add_column(col, justify="right")
    zero = np.zeros(2, dtype=np.float32)
    for n in (int(v) for v in args.followers.split(",")):
        cfg = config_of(n)
        law_cfg = with_law(cfg, POLICY)
        rounds = []
        for _ in range(args.repeat):
            apf = run_rate(cfg, args.steps)
            run = run_rate(law_cfg, args.steps)
            env, left = env_rate(cfg, args.steps, steer)
            const, _ = env_rate(cfg, args.steps, lambda _v: zero)
            rounds.append((apf, run, env, const, left))
        med = [statistics.median(r[i] for r in rounds) for i in range(4)]
        table.add_row(str(n), *(f"{v:,.0f}" for v in med),
                      spread([r[1] / r[2] for r in rounds]), str(min(r[4] for r in rounds)))
    Console(width=130).print(table)


if __name__ == "__main__":
    main()
