"""``swarm scenario grid --followers N``: write a generated config (a normal TOML file)."""

from __future__ import annotations

import argparse
from pathlib import Path

import tomli_w
from rich.console import Console

from swarm.config import ConfigError, parse_config
from swarm.files import write_text_atomic
from swarm.runner.scenarios import grid_scenario


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("scenario", help="write a generated config (e.g. a grid of N)")
    p.add_argument("kind", choices=("grid",))
    p.add_argument("--followers", type=int, required=True, metavar="N")
    p.add_argument("--seed", type=int, default=0, help="where the followers start")
    p.add_argument("-o", "--out", metavar="TOML", help="default: swarmN.toml here")
    p.add_argument("--force", action="store_true", help="replace the file if it exists")


def run(args: argparse.Namespace, console: Console) -> int:
    try:
        doc = grid_scenario(args.followers, args.seed)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    out = Path(args.out or f"swarm{args.followers}.toml")
    if out.exists() and not out.is_dir() and not args.force:  # a folder: write_text says so
        raise ConfigError(f"{out}: exists already (--force replaces it)")
    parse_config(doc, str(out))  # what is written must be a valid config
    write_text_atomic(out, f"# generated: swarm scenario grid --followers {args.followers} "
                           f"--seed {args.seed}\n" + tomli_w.dumps(doc))
    console.print(f"wrote {out} ({args.followers} followers)")
    return 0
