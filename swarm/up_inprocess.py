"""``swarm up CONFIG --in-process``: run every role in this process."""

from __future__ import annotations

import os
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from swarm.config import Config, config_toml
from swarm.inprocess import run_in_process
from swarm.logs.writer import Recording, RunLogWriter, write_run_metadata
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
        write_text_atomic(out_dir / "config.toml", config_toml(cfg))
        run = f"{cfg.name}-inproc-{os.getpid()}"
        log = RunLogWriter(out_dir / "run.mcap")
        try:
            config_text = (out_dir / "config.toml").read_text(encoding="utf-8")
            write_run_metadata(log, run, config_path, seed, config_text)
            recording = Recording(log, config_text)
            outcome = run_in_process(
                cfg, progress=show, seed=seed,
                sink=lambda leaf, _t, data: recording.record(f"swarm/{run}/{leaf}", data))
        finally:
            log.finish()
    w = outcome.world
    result = build_result(cfg, config_path=config_path, seed=seed, completed=outcome.completed,
                          ticks=outcome.ticks, sim_time_s=outcome.sim_time_s,
                          wall_time_s=outcome.wall_time_s, poses=dict(w.poses),
                          collisions=w.collisions, min_separation=w.min_separation,
                          min_clearance=w.min_clearance, mode="in-process",
                          events=outcome.events, reason=outcome.reason,
                          parked=outcome.done["parked"],
                          slots={r: (v[0], v[1]) for r, v in outcome.done["slots"].items()},
                          extra={"path": [list(p) for p in outcome.path], "run_id": run,
                                 "mcap": "run.mcap"})
    write_json_atomic(out_dir / "result.json", result)
    print_summary(console, cfg, result)
    console.print(f"wrote {out_dir / 'result.json'} and {out_dir / 'run.mcap'}")
    return 0 if run_succeeded(result) else 1
