"""``swarm law check NAME [--config FILE]`` and ``swarm law list`` (docs/laws.md)."""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.table import Table

EXIT_OK, EXIT_FAILED = 0, 1


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("law", help="check a follower law against the contract; list the laws")
    laws = p.add_subparsers(dest="law_command", required=True)
    c = laws.add_parser("check", help="feed a law the observations of a short in-process run "
                                      "and report what breaks the contract (exit 0 or 1)")
    c.add_argument("name", metavar="NAME",
                   help="a built-in, an entry point of group swarm.laws or module:attr")
    c.add_argument("--config", metavar="FILE",
                   help="the run to take observations from (default configs/exp7.toml)")
    c.add_argument("--robot", metavar="ID", help="the follower whose observations (default "
                                                 "the config's first)")
    c.add_argument("--seconds", type=float, default=None, metavar="S",
                   help="simulated seconds of that run (default 5)")
    laws.add_parser("list", help="the built-in laws and those installed (entry points)")


def run(args: argparse.Namespace, console: Console) -> int:
    if args.law_command == "list":
        return _list(console)
    from swarm.runner.lawcheck import DEFAULT_SECONDS, check
    report = check(args.name, args.config, args.robot,
                   DEFAULT_SECONDS if args.seconds is None else args.seconds)
    console.print(f"law {report.law} on {report.robot} of {report.config}: fed the "
                  f"{report.observations} observations of {report.seconds:g} s of sim time",
                  markup=False, highlight=False)
    from swarm.model.laws.check import all_pass
    table = Table(show_header=False, box=None, pad_edge=False)
    for column in ("verdict", "check", "detail"):
        table.add_column(column, overflow="fold", no_wrap=column != "detail")
    for f in report.findings:
        verdict = {True: "[green]PASS[/]", False: "[red]FAIL[/]", None: "[dim]n/a[/]"}[f.ok]
        table.add_row(verdict, f.name, f.detail)
    console.print(table)
    failed = [f.name for f in report.findings if f.ok is False]
    if all_pass(report.findings):
        console.print(f"[green]all {len(report.findings)} checks pass[/]")
        return EXIT_OK
    console.print(f"[red]{len(failed)} of {len(report.findings)} checks fail: "
                  f"{', '.join(failed)}[/]")
    return EXIT_FAILED


def _list(console: Console) -> int:
    from swarm.runner.lawcheck import known_laws
    table = Table(show_header=True, header_style="bold", box=None, pad_edge=False)
    for column in ("name", "from", "module:attr", "what"):
        table.add_column(column, overflow="fold")
    for law in known_laws():
        table.add_row(law.name, law.source, law.target, law.summary)
    console.print(table)
    return EXIT_OK
