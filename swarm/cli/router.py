"""``swarm router``: a zenoh router of one host, embedded in a Python process.

The conventions are zenohd's: ``-l/--listen ENDPOINT`` (repeatable), ``-e/--connect
ENDPOINT`` (other routers, repeatable), ``-c/--config FILE`` (a zenoh JSON5 config,
e.g. a secure run's ``router.json5``); multicast scouting is off, as in every
session of swarm. It runs until SIGINT or SIGTERM. ``docs/deployment.md`` says how
routers per host grow a run over many hosts.
"""

from __future__ import annotations

import argparse
import signal
import threading

import zenoh
from rich.console import Console

from swarm.bus.session import make_config, zenoh_reason
from swarm.config import ConfigError
from swarm.runner.options import is_loopback


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("router", help="a zenoh router for this host (zenohd's conventions)")
    p.add_argument("-l", "--listen", action="append", default=[], metavar="ENDPOINT")
    p.add_argument("-e", "--connect", action="append", default=[], metavar="ENDPOINT",
                   help="another router to link to (e.g. tcp/HOST:7447)")
    p.add_argument("-c", "--config", metavar="FILE", help="a zenoh JSON5 config instead")
    p.add_argument("--insecure", action="store_true",
                   help="allow a plain endpoint other hosts can reach (docs/security.md)")


def run(args: argparse.Namespace, console: Console) -> int:
    if args.config:
        try:
            conf = zenoh.Config.from_file(args.config)
        except zenoh.ZError as exc:
            raise ConfigError(f"-c: {args.config}: {zenoh_reason(exc)}") from None
    else:
        if not args.listen:
            raise ConfigError("--listen: give at least one endpoint (or -c FILE)")
        exposed = [e for e in args.listen if not is_loopback(e) and not e.startswith("tls/")]
        if exposed and not args.insecure:
            raise ConfigError(f"--listen: {exposed[0]} is reachable from other hosts without "
                              "TLS; add --insecure to accept that, or use -c with a secure "
                              "router config")
        try:
            conf = make_config("router", listen=args.listen, connect=args.connect)
        except zenoh.ZError as exc:
            raise ConfigError(f"--listen/--connect: {zenoh_reason(exc)}") from None
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    try:
        session = zenoh.open(conf)
    except zenoh.ZError as exc:
        raise ConfigError(f"cannot start the router: {zenoh_reason(exc)}") from None
    try:
        console.print(f"swarm router {session.zid()}: listening on "
                      f"{', '.join(args.listen) or '(config)'}"
                      + (f", linked to {', '.join(args.connect)}" if args.connect else ""),
                      highlight=False)
        while not stop.wait(0.2):
            pass
    finally:
        session.close()
    return 0
