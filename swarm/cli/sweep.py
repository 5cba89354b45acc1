"""``swarm sweep CONFIG``: a grid of runs over latency × dropout × seeds."""

from __future__ import annotations

import argparse
import math

from rich.console import Console

from swarm.config import ConfigError, load_config
from swarm.runner.outputs import resolve_run_dir
from swarm.runner.sweep import SweepOptions, parse_list, run_sweep


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("sweep", help="run a grid of latency × dropout × seeds")
    p.add_argument("config")
    p.add_argument("--latency", default="0,0.05,0.1,0.2,0.4", help="comma-separated, s")
    p.add_argument("--dropout", default="0,0.1,0.3", help="comma-separated probabilities")
    p.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 per grid point")
    p.add_argument("--jobs", type=int, default=1, help="runs at a time")
    p.add_argument("--out", metavar="DIR", help="default runs/sweep-<name>-<time>/")
    p.add_argument("--pose-noise", metavar="SIGMAS",
                   help="comma-separated σ (m) of the pose noise the controllers see "
                        "(default: the config's [noise])")
    p.add_argument("--preset", choices=("swarm", "paper"),
                   help="run every point under this preset (default: the config's)")
    p.add_argument("--run-timeout", type=float, default=600.0, metavar="S",
                   help="wall-clock limit of one run (s); a run that hits it is reported")
    p.add_argument("--force", action="store_true",
                   help="allow --out onto an earlier sweep's folder")
    p.add_argument("--in-process", action="store_true",
                   help="run each point in-process (same poses as distributed, faster)")


def run(args: argparse.Namespace, console: Console) -> int:
    cfg = load_config(args.config)
    if args.seeds < 1:
        raise ConfigError(f"--seeds: must be >= 1 (got {args.seeds})")
    if args.jobs < 1:
        raise ConfigError(f"--jobs: must be >= 1 (got {args.jobs})")
    if not args.run_timeout > 0:
        raise ConfigError(f"--run-timeout: must be > 0 (got {args.run_timeout})")
    out_dir = resolve_run_dir(args.out, f"sweep-{cfg.name}")
    if (out_dir / "sweep.csv").exists() and not args.force:
        raise ConfigError(f"--out: {out_dir} holds an earlier sweep (sweep.csv); give "
                          "--force to overwrite it, or another folder")
    opts = SweepOptions(args.config, parse_list("--latency", args.latency, 0.0, math.inf),
                        parse_list("--dropout", args.dropout, 0.0, 1.0), args.seeds,
                        args.jobs, out_dir, args.in_process, args.run_timeout,
                        None if args.pose_noise is None else
                        tuple(parse_list("--pose-noise", args.pose_noise, 0.0, math.inf)),
                        args.preset)
    return run_sweep(opts, console)
