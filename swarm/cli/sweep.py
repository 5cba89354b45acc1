"""``swarm sweep CONFIG``: a grid of runs over any axes (faults, noise, law, config keys)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rich.console import Console

from swarm.config import load_config
from swarm.runner.outputs import resolve_run_dir
from swarm.runner.sweep.axes import cli_axes
from swarm.runner.sweep.engine import SweepSpec, sweep_to_console


class _Axis(argparse.Action):
    """An axis flag: kept with the others in the order given (the grid's order); a
    built-in given twice keeps its last values, ``--set`` adds one axis a time."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: str | Sequence[Any] | None, option_string: str | None = None
                 ) -> None:
        given = [g for g in getattr(namespace, "axes", None) or []
                 if self.dest == "set" or g[0] != self.dest]
        namespace.axes = [*given, (self.dest, str(values))]


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("sweep", help="run a grid of runs over faults, noise, laws or any "
                                     "config key, × seeds")
    p.set_defaults(axes=[])
    p.add_argument("config")
    g = p.add_argument_group(
        "axes (in the order given, the first outermost; none given: --latency "
        "0,0.05,0.1,0.2,0.4 --dropout 0,0.1,0.3)")
    g.add_argument("--latency", action=_Axis, metavar="S,...", help="delays, simulated s")
    g.add_argument("--jitter", action=_Axis, metavar="S,...", help="jitter half-widths, s")
    g.add_argument("--dropout", action=_Axis, metavar="P,...", help="loss probabilities")
    g.add_argument("--pose-noise", action=_Axis, dest="pose_noise", metavar="SIGMAS",
                   help="σ (m) of the noise on the positions the controllers see")
    g.add_argument("--law", action=_Axis, metavar="NAME,...",
                   help="every follower's law (apf, lphi, consensus, module:attr, ...)")
    g.add_argument("--preset", action=_Axis, metavar="NAME,...", help="swarm, paper")
    g.add_argument("--set", action=_Axis, metavar="KEY=V1,V2,...",
                   help="a config key by its dotted name (apf.k_att=0.3,0.5); each value a "
                        "TOML value, split on the commas outside [] {} and quotes "
                        "(repeatable: one axis each)")
    p.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 per grid point")
    p.add_argument("--jobs", type=int, default=1, help="runs at a time")
    p.add_argument("--x", metavar="AXIS",
                   help="the figure's x axis (default: the first with more than one value)")
    p.add_argument("--out", metavar="DIR", help="default runs/sweep-<name>-<time>/")
    p.add_argument("--run-timeout", type=float, default=600.0, metavar="S",
                   help="wall-clock limit of one run (s); a run that hits it is reported")
    p.add_argument("--force", action="store_true",
                   help="allow --out onto an earlier sweep's folder")
    p.add_argument("--in-process", action="store_true",
                   help="run each point in-process (same poses as distributed, faster)")


def run(args: argparse.Namespace, console: Console) -> int:
    cfg = load_config(args.config)
    axes = cli_axes(args.axes)
    spec = SweepSpec(cfg, args.config, tuple(axes), seeds=args.seeds, jobs=args.jobs,
                     in_process=args.in_process, run_timeout_s=args.run_timeout,
                     out_dir=resolve_run_dir(args.out, f"sweep-{cfg.name}"),
                     config_file=Path(args.config), x=args.x, force=args.force)
    return sweep_to_console(spec, console)
