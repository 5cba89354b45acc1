"""``swarm node ROLE CONFIG``: run one role of a swarm as this process."""

from __future__ import annotations

import argparse
import math

from rich.console import Console

from swarm.bus.messages import ID_PATTERN, is_robot_id, run_flag_refusal
from swarm.config import ConfigError
from swarm.nodes.base import ROUTER_WAIT_S, STARTUP_TIMEOUT_S
from swarm.nodes.main import ROLES, NodeOptions, run_node
from swarm.runner.options import parse_foxglove


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("node", help="run one role (world, planner, leader, follower, "
                                    "pool, recorder, viewer)")
    p.add_argument("role", choices=ROLES)
    p.add_argument("config")
    p.add_argument("--run", required=True, help="run id: the key prefix swarm/<run>/")
    p.add_argument("--robot", help="robot id (follower: f1, f2, ...)")
    p.add_argument("--robots", metavar="ID,ID,...",
                   help="pool: the followers it drives, one session for them all")
    p.add_argument("--name", metavar="NAME",
                   help="pool: its name, of its reports and --secure identity (default pool)")
    p.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT")
    p.add_argument("--mode", choices=("client", "peer", "router"), default="client",
                   help="client (default) of --connect; peer: links to the --connect "
                        "endpoints only and listens on the --listen ones only (gossip off)")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--rate", type=float, default=None, help="world: real-time factor")
    p.add_argument("--expect", action="append", default=[], metavar="ROLE/ROBOT",
                   help="world: tokens to wait for before tick 0")
    p.add_argument("--out", help="recorder: the MCAP file to write")
    p.add_argument("--hold-open", type=float, default=0.0, metavar="S",
                   help="world: do not end the run before this simulated time (joins)")
    p.add_argument("--zenoh-config", metavar="FILE",
                   help="the node's zenoh config (JSON5), e.g. RUN_DIR/secrets/f1.json5 of "
                        "a --secure run; replaces --mode/--connect/--listen")
    p.add_argument("--foxglove", metavar="[HOST:]PORT", default="127.0.0.1:8765",
                   help="viewer: where to serve Foxglove's WebSocket protocol")
    p.add_argument("--law", metavar="NAME",
                   help="follower: its law instead of the config's (docs/laws.md)")
    p.add_argument("--router-wait", type=float, default=ROUTER_WAIT_S, metavar="S",
                   help="a client (--connect) or --zenoh-config node: how long to wait for "
                        f"a router not up yet, e.g. a container (default {ROUTER_WAIT_S:g})")
    p.add_argument("--world-wait", type=float, default=STARTUP_TIMEOUT_S, metavar="S",
                   help="a controller or the recorder: how long to wait for world before "
                        f"it gives up, exit 1 (default {STARTUP_TIMEOUT_S:g})")
    p.add_argument("--with-parent", action="store_true",
                   help="exit when the launching process dies")


def run(args: argparse.Namespace, console: Console) -> int:
    if (refusal := run_flag_refusal(args.run)) is not None:
        raise ConfigError(refusal)
    host, port = parse_foxglove(args.foxglove)
    robots = tuple(r.strip() for r in args.robots.split(",")) if args.robots else ()
    if args.role == "pool" and args.robot:
        raise ConfigError("--robot: a pool drives --robots (and is called --name)")
    if args.role != "pool" and (args.robots or args.name):
        raise ConfigError(f"--{'robots' if args.robots else 'name'}: a pool's flag, not "
                          f"a {args.role}'s")
    for flag, value in (("--router-wait", args.router_wait),
                        ("--world-wait", args.world_wait)):
        if not 0 < value < math.inf:
            raise ConfigError(f"{flag}: must be a positive number of seconds, not "
                              f"{value:g}")
    if args.name is not None and not is_robot_id(args.name):
        raise ConfigError(f"--name: not a name of the bus: {args.name!r} (want "
                          f"{ID_PATTERN})")
    return run_node(NodeOptions(
        args.role, args.config, args.run, robot=args.robot or args.name or "",
        robots=robots,
        connect=tuple(args.connect), listen=tuple(args.listen), mode=args.mode,
        seed=args.seed, rate=args.rate, expect=tuple(args.expect),
        hold_open_s=args.hold_open, out=args.out, zenoh_config=args.zenoh_config,
        with_parent=args.with_parent, foxglove_host=host, foxglove_port=port,
        law=args.law, router_wait_s=args.router_wait, world_wait_s=args.world_wait))
