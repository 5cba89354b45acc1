"""``swarm secrets OUT CONFIG --run RUN``: a run's identities and zenoh configs, made ahead.

What ``swarm up --secure`` makes for itself, for runs whose processes are started
by something else (docker-compose, hosts of their own): the run's CA, a key and
certificate per process of CONFIG (and spare joiners), each process's
``<name>.json5`` and the router's ``router.json5`` with the ACL. The paths inside
the configs are ``--mount DIR`` (where the files will be seen, e.g. compose's
``/run/secrets``), the endpoint ``tls/HOST:PORT``.
"""

from __future__ import annotations

import argparse
import ipaddress
import re
from pathlib import Path

from rich.console import Console

from swarm.bus.messages import run_flag_refusal
from swarm.bus.security import JOINERS, run_roles, write_configs, write_private
from swarm.config import ConfigError, load_config, to_scenario

#: Most spare identities ``--joiners`` makes (each is a key and a rule set in the ACL).
MAX_JOINERS = 1000


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("secrets", help="make a run's identities and zenoh configs ahead "
                                       "(docker-compose, several hosts)")
    p.add_argument("out", help="a new folder for them")
    p.add_argument("config")
    p.add_argument("--run", required=True, help="the run id the processes will use")
    p.add_argument("--host", default="127.0.0.1", help="the router's host name or address")
    p.add_argument("--port", type=int, default=7447)
    p.add_argument("--mount", metavar="DIR",
                   help="where the processes will find these files (default: OUT itself)")
    p.add_argument("--joiners", type=int, default=JOINERS, metavar="N",
                   help=f"spare identities for joins by hand, j1..jN ({JOINERS}); each is "
                        "handed out with its files: give each one to one person")


def run(args: argparse.Namespace, console: Console) -> int:
    from swarm.bus.identities import make_identities  # cryptography: only this command's
    out = Path(args.out)
    if (refusal := run_flag_refusal(args.run)) is not None:
        raise ConfigError(refusal)
    host = args.host[1:-1] if args.host.startswith("[") and args.host.endswith("]") \
        else args.host
    try:
        ip: ipaddress.IPv4Address | ipaddress.IPv6Address | None = ipaddress.ip_address(host)
    except ValueError:
        ip = None
    if ip is None and not re.fullmatch(r"[A-Za-z0-9_]([A-Za-z0-9._-]*[A-Za-z0-9_])?", host):
        raise ConfigError(f"--host: {args.host!r} is no host name or address")
    if not 0 < args.port < 65536:
        raise ConfigError(f"--port: want 1..65535 (got {args.port})")
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out}: is a file, not a folder")
    if out.exists() and any(out.iterdir()):
        raise ConfigError(f"{out}: not empty; identities are made once per run")
    if not 0 <= args.joiners <= MAX_JOINERS:
        raise ConfigError(f"--joiners: want 0..{MAX_JOINERS} (got {args.joiners})")
    sc = to_scenario(load_config(args.config))
    roles = run_roles([*sc.follower_ids, *sc.scheduled_join_ids], args.joiners)
    endpoint = f"tls/{f'[{host}]' if ip is not None and ip.version == 6 else host}:{args.port}"
    make_identities(out, list(roles), hosts=sorted({host, "127.0.0.1", "localhost"}))
    written = write_configs(out, endpoint, roles, args.run)
    if args.mount:
        local = str(out.resolve())
        for path in written.values():  # private from the first byte, as they were
            write_private(path, path.read_text().replace(local, args.mount.rstrip("/"))
                          .encode())
    console.print(f"wrote {len(written)} configs and identities for run {args.run!r} "
                  f"({endpoint}) to {out}")
    return 0
