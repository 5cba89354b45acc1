"""``swarm up CONFIG --in-process``: every role in this process, the same files."""

from __future__ import annotations

from collections.abc import Callable

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from swarm.config import config_toml
from swarm.files import write_text_atomic
from swarm.logs.writer import Recording, RunLogWriter, write_run_metadata
from swarm.model.world import World
from swarm.run.inprocess import RunOutcome, run_in_process
from swarm.run.outputs import RunContext, finish_run

#: Progress is redrawn every this many ticks.
PROGRESS_EVERY = 50


def up_in_process(ctx: RunContext, record: bool, console: Console) -> int:
    """Run the scenario here, writing ``config.toml``, ``run.mcap`` (unless not
    ``record``) and ``result.json``; the exit code."""
    config_text = config_toml(ctx.cfg)
    write_text_atomic(ctx.out_dir / "config.toml", config_text)
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                  TextColumn("sim {task.fields[t]:.1f} s"), TimeElapsedColumn(),
                  console=console, transient=True) as progress:
        task = progress.add_task(f"{ctx.cfg.name} ({ctx.cfg.preset}, in-process)",
                                 total=ctx.scenario.max_time_s, t=0.0)

        def show(world: World) -> None:
            if world.tick % PROGRESS_EVERY == 0:
                progress.update(task, completed=world.time, t=world.time)

        outcome = _run_recorded(ctx, config_text, show) if record else \
            run_in_process(ctx.scenario, ctx.seed, progress=show, keep_trajectory=False)
    extra = {"path": [list(p) for p in outcome.path], "mcap": "run.mcap" if record else None}
    return finish_run(ctx, outcome.done, outcome.wall_time_s, outcome.events, extra, console)


def _run_recorded(ctx: RunContext, config_text: str, show: Callable[[World], None]
                  ) -> RunOutcome:
    log = RunLogWriter(ctx.out_dir / "run.mcap")
    try:
        write_run_metadata(log, ctx.run_id, ctx.config_path, ctx.seed, config_text)
        recording = Recording(log, config_text)
        prefix = f"swarm/{ctx.run_id}/"
        return run_in_process(
            ctx.scenario, ctx.seed, progress=show, keep_trajectory=False,
            sink=lambda leaf, _t, data: recording.record(prefix + leaf, data))
    finally:
        log.finish()
