"""``swarm join TARGET``: add a follower process to a running swarm."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rich.console import Console

from swarm.runner.join import JoinError, JoinOptions, hand_out_folder, parse_start, run_join


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("join", help="add a follower process to a running swarm")
    p.add_argument("target", help="the run folder of a running `swarm up`, or a zenoh "
                                  "endpoint such as tcp/127.0.0.1:7447")
    p.add_argument("--run", help="run id (needed when the router carries several runs)")
    p.add_argument("--start", metavar="X,Y,THETA", help="where the robot appears (required)")
    p.add_argument("--d", type=float, help="slot distance to the leader, m")
    p.add_argument("--phi", type=float, help="slot angle, rad (0: straight behind)")
    p.add_argument("--slot", choices=("auto",), help="pick a free slot (see swarm join -h)")
    p.add_argument("--id", help="robot id (default: the next free jN); an id whose "
                                "process died rejoins and drives its robot again")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--law", metavar="NAME",
                   help="this follower's law (default: the run's [laws] default; "
                        "docs/laws.md)")
    p.add_argument("--zenoh-config", metavar="FILE",
                   help="this joiner's zenoh config (JSON5, with --id its identity's name); "
                        "a --secure run's folder gives one of its spare identities itself")
    p.add_argument("--hand-out", metavar="DIR",
                   help="join nothing: hand the next spare identity of the --secure run "
                        "TARGET out into the new folder DIR, for one person on another host")


def run(args: argparse.Namespace, console: Console) -> int:
    try:
        if args.hand_out is not None:
            name = hand_out_folder(Path(args.target), Path(args.hand_out))
            print(f"swarm join: handed out {name} into {args.hand_out}: give it to one "
                  f"person; they join with swarm join ENDPOINT --run RUN --zenoh-config "
                  f"{Path(args.hand_out) / f'{name}.json5'} --id {name} --start X,Y,THETA")
            return 0
        if args.start is None:
            raise JoinError("--start: required (X,Y,THETA)")
        start = parse_start(args.start)
    except JoinError as exc:
        print(f"swarm join: error: {exc}", file=sys.stderr)
        return 2
    return run_join(JoinOptions(args.target, start, run=args.run, d=args.d, phi=args.phi,
                                auto_slot=args.slot == "auto", robot=args.id,
                                seed=args.seed, zenoh_config=args.zenoh_config,
                                law=args.law))
