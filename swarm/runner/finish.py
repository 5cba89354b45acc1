"""The end of every run: ``result.json`` written, the result printed, the exit code.

Both the distributed launch and the in-process run end in :func:`finish_run`. It
sits above :mod:`swarm.runner.outputs` (which builds the result) and
:mod:`swarm.runner.report` (which draws it), so neither imports the other's caller.
"""

from __future__ import annotations

from typing import Any

from rich.console import Console

from swarm.bus.session import LEASE_MS
from swarm.runner.outputs import RunContext, build_result, recorder_exit
from swarm.runner.report import print_summary
from swarm.runner.result import write_result


def finish_run(ctx: RunContext, done: dict[str, Any], wall_time_s: float,
               events: list[dict[str, Any]], extra: dict[str, Any], console: Console) -> int:
    """Write ``result.json``, print the result beside the paper's; the exit code."""
    result = build_result(ctx, done, wall_time_s, events, extra)
    path = ctx.out_dir / "result.json"
    write_result(path, result)
    print_summary(console, ctx.cfg, ctx.scenario, result)
    lost = recorder_exit(events)
    if result.mcap and result.mcap_complete is False and lost is not None:
        why = {"process_exit": f"exited ({lost.get('exit_code')}) at t = {lost['t']:.2f} s "
                               "(swarm log recover rewrites what it holds)",
               "leave": f"lost its session at t = {lost['t']:.2f} s (frozen longer than "
                        f"the {LEASE_MS / 1000:g} s lease): the ticks until it was back are "
                        "missing (swarm log verify names the first)",
               }.get(lost["kind"], f"was still running {lost.get('waited_s', 0.0):.0f} s after "
                     "the run ended, its log no longer growing, and was stopped (swarm log "
                     "recover rewrites what it holds)")
        console.print(f"wrote {path}; [yellow]{ctx.out_dir / result.mcap} is "
                      f"incomplete[/]: the recorder {why}")
    else:
        console.print(f"wrote {path}"
                      + (f" and {ctx.out_dir / result.mcap}" if result.mcap else ""))
    return 0 if result.succeeded else 1
