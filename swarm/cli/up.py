"""``swarm up CONFIG``: run an experiment, distributed or in-process."""

from __future__ import annotations

import argparse
import os

from rich.console import Console

from swarm.config import (
    ConfigError,
    load_config,
    parse_assignment,
    to_scenario,
    with_fault_overrides,
    with_law,
    with_overrides,
)
from swarm.files import private_run_files
from swarm.runner.options import (
    UpOptions,
    check_exposure,
    check_external,
    check_out_dir,
    check_port_free,
    check_secure,
    check_viewer_exposure,
    clear_earlier_run,
    parse_external,
    parse_foxglove,
    parse_hold_open,
    parse_rate,
    parse_restart,
)
from swarm.runner.outputs import RunContext, new_run_id, resolve_run_dir
from swarm.runner.pools import check_robots_per_process, parse_robots_per_process


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("up", help="run an experiment (every role its own process, or --in-process)")
    p.add_argument("config", nargs="?",
                   help="path to a TOML config, e.g. configs/exp7.toml (not with --from)")
    p.add_argument("--from", dest="from_log", metavar="FILE",
                   help="fork the run of this log (run.mcap) at its snapshot at or before "
                        "--at: its config, with --set/--law as changes (docs/replay.md)")
    p.add_argument("--at", type=float, metavar="T",
                   help="with --from: the simulated time (s) to fork at")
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
    p.add_argument("--local-transport", choices=("unix", "tcp"), default="tcp",
                   help="how the processes started here reach the embedded router: its TCP "
                        "endpoint (default) or a Unix socket private to the user")
    p.add_argument("--topology", choices=("direct", "star"), default="direct",
                   help="direct (default): world and the controllers started here link to "
                        "each other, so each tick's clock and commands skip the router; "
                        "star: everything goes through the router (--secure and --connect "
                        "runs always are)")
    p.add_argument("--no-record", action="store_true", help="do not write run.mcap")
    p.add_argument("--wait-for-joins", type=float, default=0.0, metavar="S",
                   help="keep the run open until simulated time S, for swarm join")
    p.add_argument("--preset", choices=("swarm", "paper"),
                   help="'paper': Algorithm 1 and the leader law exactly as printed, every "
                        "refinement of ours off (default: the config's preset, 'swarm')")
    p.add_argument("--law", metavar="NAME",
                   help="every follower's law: apf (the paper's, default), lphi, consensus, "
                        "an entry point of group swarm.laws or module:attr (docs/laws.md)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="assign",
                   help="change one key of the config, by its dotted name (apf.k_att=0.9, "
                        "followers.0.d=1.5; repeatable; applied after the other flags)")
    p.add_argument("--external", action="append", metavar="ID",
                   help="start no process for follower ID (repeat, or ID,ID): a controller "
                        "of your own drives it (docs/protocol.md); the run waits for it")
    p.add_argument("--robots-per-process", default="1", metavar="K",
                   help="run the followers as pools of K robots a process, one session "
                        "each (default 1: every follower its own process)")
    p.add_argument("--force", action="store_true",
                   help="allow --out onto the folder of an earlier run (its files are replaced)")
    p.add_argument("--secure", action="store_true",
                   help="mTLS identities and an access-control list for this run "
                        "(docs/security.md)")
    p.add_argument("--insecure", action="store_true",
                   help="allow --listen on an address other hosts can reach without --secure, "
                        "and --foxglove on one at all (the viewer has no authentication)")
    p.add_argument("--restart", default="no", metavar="POLICY",
                   help="'on-failure': restart a controller or the planner that dies "
                        "(3 times at most)")
    p.add_argument("--foxglove", nargs="?", const="8765", metavar="[HOST:]PORT",
                   help="serve the run live to Foxglove (WebSocket, default 127.0.0.1:8765): "
                        "open ws://HOST:PORT in Foxglove's 'Open connection'; a HOST other "
                        "hosts can reach needs --insecure (no authentication)")
    add_fault_flags(p)


def add_fault_flags(p: argparse.ArgumentParser) -> None:
    """``--latency/--jitter/--dropout``: the run-wide ``[faults]`` values."""
    g = p.add_argument_group("network faults (every link; [faults] in the config for more)")
    g.add_argument("--latency", type=float, metavar="S", help="delay in simulated seconds")
    g.add_argument("--jitter", type=float, metavar="S", help="jitter half-width (uniform)")
    g.add_argument("--dropout", type=float, metavar="P", help="Bernoulli loss probability")
    g.add_argument("--pose-noise", type=float, metavar="SIGMA_M",
                   help="σ (m) of the noise on the positions the controllers see ([noise])")


def options(args: argparse.Namespace, config_path: str | None = None) -> UpOptions:
    """The typed options of ``swarm up``'s arguments (``config_path``: a fork's log)."""
    return UpOptions(config_path or args.config, in_process=args.in_process, out=args.out,
                     rate=parse_rate(args.rate), connect=args.connect, listen=args.listen,
                     record=not args.no_record,
                     hold_open_s=parse_hold_open(args.wait_for_joins),
                     restart=parse_restart(args.restart), force=args.force,
                     secure=args.secure, insecure=args.insecure,
                     foxglove=None if args.foxglove is None else parse_foxglove(args.foxglove),
                     local_transport=args.local_transport, topology=args.topology,
                     external=parse_external(args.external),
                     robots_per_process=parse_robots_per_process(args.robots_per_process))


def run(args: argparse.Namespace, console: Console) -> int:
    umask = private_run_files()  # the run folder and what it holds: docs/security.md
    try:
        return _run(args, console)
    finally:
        os.umask(umask)  # a caller of main() in this process keeps its own


def _run(args: argparse.Namespace, console: Console) -> int:
    if args.from_log is not None or args.at is not None:
        return _fork(args, console)
    if args.config is None:
        raise ConfigError("up: a CONFIG to run, or --from FILE --at T to fork a run's log")
    opts = options(args)
    if not opts.in_process:
        from swarm.runner.nodeserver import start_node_server
        start_node_server()  # started already by the swarm command itself, if run by it
    check_exposure(opts.listen, opts.secure, opts.insecure)
    check_secure(opts)
    if opts.foxglove is not None:
        check_viewer_exposure(opts.foxglove[0], opts.insecure, "--foxglove")
        check_port_free(*opts.foxglove)
    cfg = with_fault_overrides(load_config(opts.config_path), latency=args.latency,
                               jitter=args.jitter, dropout=args.dropout, seed=args.seed,
                               preset=args.preset, pose_noise=args.pose_noise)
    cfg = with_law(cfg, args.law)
    cfg = with_overrides(cfg, dict(parse_assignment(a) for a in args.assign))
    sc = to_scenario(cfg)
    check_external(opts.external, sc.follower_ids + sc.scheduled_join_ids, opts.in_process)
    check_robots_per_process(opts.robots_per_process, opts.in_process)
    out_dir = resolve_run_dir(opts.out, cfg.name)
    check_out_dir(out_dir, opts.force)
    ctx = RunContext(cfg, sc, opts.config_path, out_dir, cfg.sim.seed,
                     new_run_id(cfg.name), "in-process" if opts.in_process else "distributed")
    return _launch(ctx, opts, console)


def _fork(args: argparse.Namespace, console: Console) -> int:
    """``--from FILE --at T``: a fork of a run's log (swarm.runner.fork)."""
    from swarm.runner.fork import plan_fork

    if args.from_log is None or args.at is None:
        raise ConfigError("--from: needs --at T (and --at needs --from FILE)")
    if args.config is not None:
        raise ConfigError(f"--from: forks the config of its log; no CONFIG ({args.config})")
    if args.external:
        raise ConfigError("--external: a fork restores every controller of its parent")
    if args.robots_per_process != "1":
        raise ConfigError("--robots-per-process: a fork starts a process per follower "
                          "(each restored from its own file); fork without it")
    cfg, fork = plan_fork(args.from_log, args.at, args.law, args.assign, {
        "latency": args.latency, "jitter": args.jitter, "dropout": args.dropout,
        "seed": args.seed, "preset": args.preset, "pose_noise": args.pose_noise})
    opts = options(args, config_path=args.from_log)
    check_exposure(opts.listen, opts.secure, opts.insecure)
    check_secure(opts)
    if opts.foxglove is not None:
        check_viewer_exposure(opts.foxglove[0], opts.insecure, "--foxglove")
        check_port_free(*opts.foxglove)
    out_dir = resolve_run_dir(opts.out, cfg.name)
    check_out_dir(out_dir, opts.force)
    ctx = RunContext(cfg, to_scenario(cfg), args.from_log, out_dir, cfg.sim.seed,
                     new_run_id(cfg.name), "in-process" if opts.in_process else "distributed",
                     fork)
    if not opts.in_process:
        from swarm.runner.nodeserver import start_node_server
        start_node_server()
    console.print(f"swarm: forking {fork.parent_run} at tick {fork.tick} "
                  f"(t = {fork.snapshot.t:g} s)" +
                  (f" with {', '.join(fork.changes)}" if fork.changes else ""),
                  markup=False, highlight=False)
    return _launch(ctx, opts, console)


def _launch(ctx: RunContext, opts: UpOptions, console: Console) -> int:
    if opts.force:
        clear_earlier_run(ctx.out_dir)
    if opts.in_process:
        from swarm.runner.up_inprocess import up_in_process
        return up_in_process(ctx, opts.record, console, opts.foxglove, opts.rate)
    from swarm.runner.distributed import up_distributed
    return up_distributed(ctx, opts, console)
