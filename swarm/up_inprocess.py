"""``swarm up CONFIG --in-process``: run every role in this process."""

from __future__ import annotations

import os
from pathlib import Path

import tomli_w
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from swarm.bus.codec import encode
from swarm.config import Config, config_document
from swarm.inprocess import run_in_process
from swarm.logs.writer import RunLogWriter, write_run_metadata
from swarm.model.world import World
from swarm.report import print_summary
from swarm.results import build_result, run_succeeded, write_json_atomic, write_text_atomic


def run_up_in_process(cfg: Config, config_path: str, out_dir: Path, seed: int,
                      console: Console) -> int:
    max_time = cfg.sim.max_time_s
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                  TextColumn("sim {task.fields[t]:.1f} s"), TimeElapsedColumn(),
                  console=console, transient=True) as progress:
        task = progress.add_task(f"{cfg.name} (in-process)", total=max_time, t=0.0)

        def show(world: World) -> None:
            if world.tick % 50 == 0:
                progress.update(task, completed=world.time, t=world.time)

        out_dir.mkdir(parents=True, exist_ok=True)
        write_text_atomic(out_dir / "config.toml", tomli_w.dumps(config_document(cfg)))
        run = f"{cfg.name}-inproc-{os.getpid()}"
        log = RunLogWriter(out_dir / "run.mcap")
        try:
            write_run_metadata(log, run, config_path, seed,
                               (out_dir / "config.toml").read_text(encoding="utf-8"))
            outcome = run_in_process(
                cfg, progress=show, seed=seed,
                sink=lambda leaf, t, data: log.write(f"swarm/{run}/{leaf}", round(t * 1e9),
                                                     data))
            log.write(f"swarm/{run}/event/done", round(outcome.sim_time_s * 1e9),
                      encode({"t": outcome.sim_time_s, "tick": outcome.ticks,
                              "completed": outcome.completed}))
        finally:
            log.finish()
    w = outcome.world
    result = build_result(cfg, config_path=config_path, seed=seed, completed=outcome.completed,
                          ticks=outcome.ticks, sim_time_s=outcome.sim_time_s,
                          wall_time_s=outcome.wall_time_s, poses=dict(w.poses),
                          collisions=w.collisions, min_separation=w.min_separation,
                          min_clearance=w.min_clearance, mode="in-process",
                          events=outcome.events, reason=outcome.reason,
                          extra={"path": [list(p) for p in outcome.path], "run_id": run,
                                 "mcap": "run.mcap"})
    write_json_atomic(out_dir / "result.json", result)
    print_summary(console, cfg, result)
    console.print(f"wrote {out_dir / 'result.json'} and {out_dir / 'run.mcap'}")
    return 0 if run_succeeded(result) else 1
