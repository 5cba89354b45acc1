"""The ``swarm`` command line."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

from rich.console import Console

from swarm import __version__
from swarm.config import ConfigError, load_config, with_fault_overrides

EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE = 0, 1, 2


def _add_up(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("up", help="run an experiment (every role its own process, or --in-process)")
    p.add_argument("config", help="path to a TOML config, e.g. configs/exp7.toml")
    p.add_argument("--in-process", action="store_true",
                   help="run every role inside this process (the reference run)")
    p.add_argument("--out", metavar="DIR", help="output folder (default runs/<name>-<time>/)")
    p.add_argument("--seed", type=int, default=None, help="run seed (default: sim.seed)")
    p.add_argument("--rate", default="max",
                   help="real-time factor: 'max' (as fast as the lockstep allows) or a number")
    p.add_argument("--connect", metavar="ENDPOINT",
                   help="use this zenoh router (e.g. tcp/HOST:7447) instead of an embedded one")
    p.add_argument("--listen", metavar="ENDPOINT",
                   help="endpoint of the embedded router (default tcp/127.0.0.1:<free port>)")
    p.add_argument("--no-record", action="store_true", help="do not start the recorder")
    p.add_argument("--wait-for-joins", type=float, default=0.0, metavar="S",
                   help="keep the run open until simulated time S, for swarm join")
    p.add_argument("--restart", default="no", metavar="POLICY",
                   help="'on-failure': restart a controller process that dies (3 times at most)")
    add_fault_flags(p)


def add_fault_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("network faults (every link; [faults] in the config for more)")
    g.add_argument("--latency", type=float, metavar="S", help="delay in simulated seconds")
    g.add_argument("--jitter", type=float, metavar="S", help="jitter half-width (uniform)")
    g.add_argument("--dropout", type=float, metavar="P", help="Bernoulli loss probability")


def _add_sweep(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run a grid of latency × dropout × seeds")
    p.add_argument("config")
    p.add_argument("--latency", default="0,0.05,0.1,0.2,0.4", help="comma-separated, s")
    p.add_argument("--dropout", default="0,0.1,0.3", help="comma-separated probabilities")
    p.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 per grid point")
    p.add_argument("--jobs", type=int, default=1, help="runs at a time")
    p.add_argument("--out", metavar="DIR", help="default runs/sweep-<name>-<time>/")
    p.add_argument("--in-process", action="store_true",
                   help="run each point in-process (same poses as distributed, faster)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm", description="Leader-follower robot formations on a Zenoh bus.")
    parser.add_argument("--version", action="version", version=f"swarm {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_up(sub)
    _add_sweep(sub)
    from swarm.join import add_join_parser
    add_join_parser(sub)
    from swarm.logs.cli import add_log_parser
    add_log_parser(sub)
    from swarm.nodes.main import add_node_parser
    add_node_parser(sub)
    return parser


def _cmd_up(args: argparse.Namespace, console: Console) -> int:
    cfg = load_config(args.config)
    cfg = with_fault_overrides(cfg, latency=args.latency, jitter=args.jitter,
                               dropout=args.dropout, seed=args.seed)
    seed = cfg.sim.seed
    from swarm.rundir import resolve_run_dir
    out_dir = resolve_run_dir(args.out, cfg.name)
    if args.in_process:
        from swarm.up_inprocess import run_up_in_process
        return run_up_in_process(cfg, args.config, out_dir, seed, console)
    from swarm.launch import run_up_distributed
    return run_up_distributed(cfg, args, out_dir, seed, console)


def _cmd_sweep(args: argparse.Namespace, console: Console) -> int:
    from swarm.rundir import resolve_run_dir
    from swarm.sweep import parse_list, run_sweep
    cfg = load_config(args.config)
    latencies = parse_list("--latency", args.latency, 0.0, math.inf)
    dropouts = parse_list("--dropout", args.dropout, 0.0, 1.0)
    if args.seeds < 1:
        raise ConfigError(f"--seeds: must be >= 1 (got {args.seeds})")
    if args.jobs < 1:
        raise ConfigError(f"--jobs: must be >= 1 (got {args.jobs})")
    out = resolve_run_dir(args.out, f"sweep-{cfg.name}")
    return run_sweep(args.config, latencies, dropouts, args.seeds, args.jobs, out,
                     args.in_process, console)


def _glue_negative_values(argv: list[str]) -> list[str]:
    """``--start -2.5,3.5,0`` means ``--start=-2.5,3.5,0`` (argparse reads -2.5… as a flag)."""
    out: list[str] = []
    it = iter(argv)
    for arg in it:
        if arg in ("--start",):
            value = next(it, None)
            out.append(arg if value is None else f"{arg}={value}")
        else:
            out.append(arg)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(_glue_negative_values(list(
        sys.argv[1:] if argv is None else argv)))
    console = Console()
    err = Console(stderr=True)
    try:
        if args.command == "up":
            return _cmd_up(args, console)
        if args.command == "sweep":
            return _cmd_sweep(args, console)
        if args.command == "log":
            from swarm.logs.cli import run_log
            return run_log(args, console)
        if args.command == "join":
            from swarm.join import run_join
            return run_join(args)
        if args.command == "node":
            from swarm.nodes.main import run_node
            return run_node(args)
    except ConfigError as exc:
        err.print(f"swarm: error: {exc}", markup=False, highlight=False, soft_wrap=True)
        return EXIT_USAGE
    except KeyboardInterrupt:
        err.print("swarm: interrupted", markup=False)
        return 130
    return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
