"""``swarm node ROLE CONFIG``: run one role of a swarm as this process."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import zenoh

from swarm.config import load_config
from swarm.nodes.base import Node, NodeStopped, block_signals, exit_with_parent

ROLES = ("world", "planner", "leader", "follower", "recorder")


def add_node_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("node", help="run one role (world, planner, leader, follower, recorder)")
    p.add_argument("role", choices=ROLES)
    p.add_argument("config")
    p.add_argument("--run", required=True, help="run id: the key prefix swarm/<run>/")
    p.add_argument("--robot", help="robot id (follower: f1, f2, ...)")
    p.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT")
    p.add_argument("--mode", choices=("client", "peer", "router"), default="client")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--rate", type=float, default=None, help="world: real-time factor")
    p.add_argument("--expect", action="append", default=[], metavar="ROLE/ROBOT",
                   help="world: tokens to wait for before tick 0")
    p.add_argument("--out", help="recorder: the MCAP file to write")
    p.add_argument("--hold-open", type=float, default=0.0, metavar="S",
                   help="world: do not end the run before this simulated time (joins)")
    p.add_argument("--with-parent", action="store_true",
                   help="exit when the launching process dies")


def node_entry(argv: list[str], log_path: str) -> None:
    """A node process forked by ``swarm up`` (multiprocessing's forkserver).

    Detaches from the terminal's process group (Ctrl-C goes to the launcher,
    which stops the nodes in order), sends its output to ``log_path`` and runs
    ``swarm node ARGV``; its exit code is the node's.
    """
    os.setsid()
    fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    parser = argparse.ArgumentParser(prog="swarm")
    add_node_parser(parser.add_subparsers(dest="command"))
    sys.exit(run_node(parser.parse_args(["node", *argv])))


#: What the forkserver imports once, so that every node it forks starts warm.
PRELOAD = ["swarm.nodes.forkserver_guard", "swarm.nodes.main", "swarm.nodes.world",
           "swarm.nodes.controller",
           "swarm.nodes.planner", "swarm.nodes.recorder", "swarm.model.controllers",
           "swarm.config"]


def run_node(args: argparse.Namespace) -> int:
    block_signals()
    cfg = load_config(args.config)
    seed = cfg.sim.seed if args.seed is None else args.seed
    robot = args.robot or {"follower": ""}.get(args.role, args.role)
    if args.role == "follower" and cfg.slot_of(robot) is None:
        known = cfg.follower_ids + cfg.scheduled_join_ids
        print(f"swarm node: error: --robot: {robot!r} is not a follower of {args.config} "
              f"({', '.join(known)}); use swarm join for a new one", file=sys.stderr)
        return 2
    node = None
    try:
        if args.with_parent:
            exit_with_parent()
        try:
            node = Node.open(args.role, robot, args.run, args.mode, args.connect, args.listen)
        except zenoh.ZError as exc:
            print(f"swarm node {args.role}: error: cannot open a zenoh session "
                  f"({', '.join(args.connect + args.listen) or 'no endpoint'}): {exc}",
                  file=sys.stderr)
            return 2
        if args.role == "world":
            from swarm.nodes.world import run_world
            run_world(node, cfg, args.rate, args.expect, seed, args.hold_open)
        elif args.role == "planner":
            from swarm.nodes.planner import run_planner
            run_planner(node, cfg)
        elif args.role == "leader":
            from swarm.nodes.controller import run_leader
            run_leader(node, cfg, seed)
        elif args.role == "follower":
            from swarm.nodes.controller import run_follower
            run_follower(node, cfg, seed)
        else:
            from swarm.nodes.recorder import run_recorder
            out = Path(args.out or "run.mcap")
            run_recorder(node, out, Path(args.config).read_text(encoding="utf-8"),
                         args.config, seed)
    except NodeStopped as exc:
        if not exc.ok or str(exc).startswith("signal"):
            print(f"swarm node {args.role} {robot}: stopped: {exc}", file=sys.stderr)
        return 0 if exc.ok else 1
    finally:
        if node is not None:
            node.close()
    return 0
