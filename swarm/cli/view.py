"""``swarm view RUN_DIR``: serve a running swarm live to Foxglove."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console

from swarm.logs.live import DEFAULT_HOST, DEFAULT_PORT


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("view", help="serve a running swarm to Foxglove (WebSocket)")
    p.add_argument("run_dir", metavar="RUN_DIR", help="the --out folder of a running swarm up")
    p.add_argument("--host", default=DEFAULT_HOST, help=f"address to listen on ({DEFAULT_HOST})")
    p.add_argument("--port", type=int, default=DEFAULT_PORT,
                   help=f"port to listen on ({DEFAULT_PORT}); open ws://HOST:PORT in Foxglove")
    p.add_argument("--insecure", action="store_true",
                   help="allow a --host other hosts can reach (the viewer has no "
                        "authentication: anyone there sees every pose)")


def run(args: argparse.Namespace, console: Console) -> int:
    from swarm.runner.view import view_run
    return view_run(Path(args.run_dir), args.host, args.port, args.insecure)
