"""``swarm replay FILE --robot ID [--law NAME] [--plot FILE]``: run one robot's controller
again on the observations its log holds and compare its commands with the logged ones
(exit 0 identical, 1 not, 2 bad input)."""

from __future__ import annotations

import argparse

from rich.console import Console

from swarm.config import ConfigError


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("replay", help="run a robot's controller again on what it observed in "
                                      "a log; compare its commands with the logged ones")
    p.add_argument("file", help="the run's log (run.mcap)")
    p.add_argument("--robot", required=True, metavar="ID",
                   help="the robot: leader, or a follower's id")
    p.add_argument("--law", metavar="NAME",
                   help="a follower's law instead of its own (what-if: then differences "
                        "are expected): apf, lphi, consensus, installed, module:attr")
    p.add_argument("--plot", metavar="FILE", help="also draw v and ω, logged and replayed, "
                                                  "against time (PNG unless FILE says)")


def run(args: argparse.Namespace, console: Console) -> int:
    from swarm.cli.log import reading
    from swarm.logs.reader import check_log_file

    path = check_log_file(args.file)
    figure = None
    if args.plot is not None:
        from swarm.logs.figure import figure_path
        try:
            figure = figure_path(args.plot, "--plot")
        except ValueError as exc:
            raise ConfigError(str(exc)) from None

    from swarm.logs.replay import replay_log
    from swarm.logs.replay_report import plot_replay, render_replay
    try:
        replayed = reading(path, lambda: replay_log(path, args.robot, args.law))
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    console.print(render_replay(replayed))
    if figure is not None:
        console.print(f"wrote {plot_replay(replayed, figure)}")
    return 0 if replayed.comparison.identical else 1
