"""``swarm up CONFIG --in-process``: every role in this process, the same files.

With ``--foxglove`` the run's sink also feeds a Foxglove WebSocket server in this
process (the Foxglove messages the log gets, converted once, plus the errors),
and ``--rate`` paces the run after each tick, so that there is something to watch;
without it the in-process run ignores ``--rate``.
"""

from __future__ import annotations

from collections.abc import Callable

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from swarm.config import config_toml
from swarm.files import make_run_folder, write_text_atomic
from swarm.logs.live import FoxgloveServer, LiveFeed
from swarm.logs.mirror import FoxgloveMirror
from swarm.logs.writer import Recording, RunLogWriter, write_run_metadata
from swarm.model.world import World
from swarm.pacing import Pacer
from swarm.process import deadline, interrupt_on_sigterm
from swarm.runner.finish import finish_run
from swarm.runner.inprocess import RunOutcome, Sink, run_in_process
from swarm.runner.outputs import RunContext

#: Progress is redrawn every this many ticks.
PROGRESS_EVERY = 50


def up_in_process(ctx: RunContext, record: bool, console: Console,
                  foxglove: tuple[str, int] | None = None, rate: float | None = None) -> int:
    """Run the scenario here, writing ``config.toml``, ``run.mcap`` (unless not
    ``record``) and ``result.json``, serving it live on ``foxglove`` (host, port) if
    given; the exit code."""
    interrupt_on_sigterm()
    config_text = config_toml(ctx.cfg)
    make_run_folder(ctx.out_dir)
    write_text_atomic(ctx.out_dir / "config.toml", config_text)
    if foxglove is None:
        return _up(ctx, record, console, config_text, None, None)
    server = FoxgloveServer(*foxglove, name=f"swarm {ctx.run_id}")
    console.print(f"swarm: Foxglove: open {server.url}")
    code = 1
    try:
        code = _up(ctx, record, console, config_text, server, rate)
        return code
    finally:
        with deadline(3.0, code, "stopping the Foxglove server"):  # result.json is written
            server.close()


def _up(ctx: RunContext, record: bool, console: Console, config_text: str,
        server: FoxgloveServer | None, rate: float | None) -> int:
    pace = Pacer(rate, 0.0 if ctx.fork is None else ctx.fork.snapshot.t)
    live = None if server is None else LiveFeed(FoxgloveMirror.from_text(config_text), server)
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                  TextColumn("sim {task.fields[t]:.1f} s"), TimeElapsedColumn(),
                  console=console, transient=True) as progress:
        task = progress.add_task(f"{ctx.cfg.name} ({ctx.cfg.preset}, in-process)",
                                 total=ctx.scenario.max_time_s, t=0.0)

        def show(world: World) -> None:
            if world.tick % PROGRESS_EVERY == 0:
                progress.update(task, completed=world.time, t=world.time)
            pace(world.time)

        if record:
            outcome = run_recorded(ctx, config_text, show, live)
        else:
            outcome = _run(ctx, show, None if live is None else _feeder(live))
    extra = {"path": [list(p) for p in outcome.path], "mcap": "run.mcap" if record else None}
    return finish_run(ctx, outcome.done, outcome.wall_time_s, outcome.events, extra, console)


def _run(ctx: RunContext, show: Callable[[World], None] | None, sink: Sink | None,
         keep_trajectory: bool = False) -> RunOutcome:
    """The run of ``ctx`` in this process: from tick 0, or a fork's from its snapshot."""
    if ctx.fork is None:
        return run_in_process(ctx.scenario, ctx.seed, progress=show,
                              keep_trajectory=keep_trajectory, sink=sink)
    from swarm.runner.fork import fork_in_process
    return fork_in_process(ctx.scenario, ctx.seed, ctx.fork.snapshot, progress=show, sink=sink,
                           keep_trajectory=keep_trajectory)


def _feeder(live: LiveFeed) -> Sink:
    def feed(leaf: str, _t: float, data: bytes) -> None:
        live.feed(leaf.split("/"), data)
    return feed


def run_recorded(ctx: RunContext, config_text: str, show: Callable[[World], None] | None,
                 live: LiveFeed | None, keep_trajectory: bool = False) -> RunOutcome:
    """The in-process run of ``ctx``, every bus message into ``run.mcap`` of its folder
    (``show``: called after each tick; ``live``: a Foxglove feed of what is logged)."""
    log = RunLogWriter(ctx.out_dir / "run.mcap")
    try:
        write_run_metadata(log, ctx.run_id, ctx.config_path, ctx.seed, config_text,
                           None if ctx.fork is None else ctx.fork.metadata())
        recording = Recording(log, config_text, live=None if live is None else live.send)
        prefix = f"swarm/{ctx.run_id}/"

        def sink(leaf: str, t: float, data: bytes) -> None:
            recording.record(prefix + leaf, data, t)
        return _run(ctx, show, sink, keep_trajectory)
    finally:
        log.finish()
