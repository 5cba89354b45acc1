"""A whole sweep: check every point, run them, write the CSVs and the figure.

:func:`run_sweep` is what ``swarm.sweep`` calls and what :func:`sweep_to_console`
(``swarm sweep``) wraps with a progress bar, the table and the crashed runs' lines.
Its folder, when it has one: ``sweep.csv`` (one row a run), ``summary.csv`` (one row
a grid point, over the seeds), ``sweep.png`` and ``runs/<point>-seed<N>/`` (each
run's ``config.toml`` and ``result.json``).
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from swarm.config import Config, ConfigError, config_toml
from swarm.runner.sweep.axes import Axis, column_of
from swarm.runner.sweep.execute import TIMED_OUT, Done, Plan, Task, run_all
from swarm.runner.sweep.figure import plot_sweep, x_axis
from swarm.runner.sweep.grid import Labels, cell, checked_configs, grid, run_columns, run_name
from swarm.runner.sweep.table import RunRow, summarise, summary_table, write_csv


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: the config (and what ``result.json`` calls it; its file, which a
    distributed run is given: None, one is written), the axes, seeds 0..seeds-1 per
    point, runs at a time, in-process or distributed, the wall-clock limit of one run
    (s), the folder (None: nothing kept), the figure's x axis (None: the first varied),
    whether an earlier sweep's folder may be written over, and how errors name what
    the sweep was given."""

    base: Config
    source: str
    axes: tuple[Axis, ...]
    seeds: int = 1
    jobs: int = 1
    in_process: bool = True
    run_timeout_s: float = 600.0
    out_dir: Path | None = None
    config_file: Path | None = None
    x: str | None = None
    force: bool = False
    labels: Labels = field(default_factory=Labels)


@dataclass(frozen=True)
class Prepared:
    """A sweep checked and planned: its spec, every run of it, the figure's x axis."""

    spec: SweepSpec
    tasks: list[Task]
    x: str | None


@dataclass(frozen=True)
class SweepOutcome:
    """What a sweep did: a row per run (grid order, seeds inner), the summary per
    point, the crashed runs, the axes, the figure's x and the folder."""

    rows: list[RunRow]
    summary: list[dict[str, Any]]
    crashed: list[Done]
    axes: tuple[Axis, ...]
    x: str | None
    out_dir: Path | None


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_counts(spec: SweepSpec) -> None:
    names = spec.labels
    for label, value in ((names.seeds, spec.seeds), (names.jobs, spec.jobs)):
        if not _is_int(value) or value < 1:
            raise ConfigError(f"{label}: must be an integer >= 1 (got {value!r})")
    t = spec.run_timeout_s
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not t > 0:
        raise ConfigError(f"{names.run_timeout}: must be > 0 (got {t!r})")


def check_out(out_dir: Path, force: bool, label: str = "--out") -> None:
    """A sweep's folder: a folder (or none yet), not an earlier sweep's unless ``force``."""
    for folder in (out_dir, *out_dir.parents):
        if folder.exists():
            if not folder.is_dir():
                raise ConfigError(f"{label}: {out_dir} is not a folder" if folder == out_dir
                                  else f"{label}: {out_dir} is under {folder}, which is "
                                  "not a folder")
            break
    if (out_dir / "sweep.csv").exists() and not force:
        instead = "give --force to overwrite it" if label == "--out" else "remove it"
        raise ConfigError(f"{label}: {out_dir} holds an earlier sweep (sweep.csv); "
                          f"{instead}, or another folder")


def prepare(spec: SweepSpec) -> Prepared:
    """The grid's every run, every point's config checked (the first refused is a
    :class:`ConfigError`): nothing has run or been written yet."""
    _check_counts(spec)
    if spec.out_dir is not None:
        check_out(spec.out_dir, spec.force, spec.labels.out)
    x = x_axis(spec.axes, spec.x, spec.labels.x)
    points = grid(spec.axes)
    configs = checked_configs(spec.base, points, spec.labels)
    tasks, names = [], set()
    runs = None if spec.out_dir is None else spec.out_dir / "runs"
    for point, cfg in zip(points, configs, strict=True):
        columns = tuple(run_columns(cfg, point).items())
        for seed in range(spec.seeds):
            name = run_name(point, seed)
            name = name if name not in names else f"p{point.index}-seed{seed}"
            names.add(name)
            tasks.append(Task(point, columns, cfg, seed, None if runs is None else runs / name))
    return Prepared(spec, tasks, x)


def execute(prepared: Prepared, on_done: Callable[[Done], None] | None = None
            ) -> SweepOutcome:
    """Run a prepared sweep and (with a folder) write its files; ``on_done`` sees each
    run end."""
    spec, tasks = prepared.spec, prepared.tasks
    with ExitStack() as stack:
        config_file = spec.config_file
        if not spec.in_process:
            tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="swarm-sweep-")))
            if spec.out_dir is None:  # a distributed run always has a folder
                tasks = [replace(t, run_dir=tmp / "runs" / f"p{t.point.index}-seed{t.seed}")
                         for t in tasks]
            if config_file is None:
                config_file = tmp / f"{spec.base.name}.toml"
                config_file.write_text(config_toml(spec.base), encoding="utf-8")
        if spec.out_dir is not None:
            spec.out_dir.mkdir(parents=True, exist_ok=True)
        plan = Plan(spec.in_process, spec.jobs, float(spec.run_timeout_s), spec.source,
                    config_file)
        done = run_all(tasks, plan, on_done or (lambda _d: None))
    done.sort(key=lambda d: (d.row.point, d.row.seed))
    rows = [d.row for d in done]
    summary = summarise(rows)
    if spec.out_dir is not None:
        write_csv(spec.out_dir / "sweep.csv", [r.as_dict() for r in rows])
        write_csv(spec.out_dir / "summary.csv", summary)
        plot_sweep(summary, spec.axes, prepared.x, spec.out_dir / "sweep.png", _title(spec))
    crashed = [d for d in done if d.row.exit_code not in (0, 1)]
    return SweepOutcome(rows, summary, crashed, spec.axes, prepared.x, spec.out_dir)


def run_sweep(spec: SweepSpec, on_done: Callable[[Done], None] | None = None
              ) -> SweepOutcome:
    """Check, run and (with a folder) write the sweep; ``on_done`` sees each run end."""
    return execute(prepare(spec), on_done)


def _title(spec: SweepSpec) -> str:
    names = [n for a in spec.axes for n in a.names]
    return f"{spec.base.name}: a sweep over {', '.join(names) or 'seeds'}" + \
        f" ({spec.seeds} seed{'s' if spec.seeds != 1 else ''} a point)"


# --- swarm sweep ------------------------------------------------------------------------

def _where(d: Done) -> str:
    """``latency 0.1 law lphi seed 2``: a run, as the console names it."""
    parts = [f"{k} {cell(v)}" for k, v in d.task.point.settings]
    return " ".join([*parts, f"seed {d.row.seed}"])


def varied_columns(axes: Sequence[Axis]) -> list[str]:
    """The columns of the axes with more than one value (all of them, if none has)."""
    varied = [column_of(n) for a in axes if len(a.values) > 1 for n in a.names]
    return varied or [column_of(n) for a in axes for n in a.names]


def sweep_to_console(spec: SweepSpec, console: Console) -> int:
    """``swarm sweep``: the sweep with its progress, table and crashed runs; exit code 1
    if a run crashed or hit the wall-clock limit."""
    prepared = prepare(spec)  # bad input is said before the progress bar shows
    with Progress(TextColumn("[bold]sweep"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("{task.fields[last]}"), TimeElapsedColumn(),
                  console=console) as progress:
        bar = progress.add_task("sweep", total=len(prepared.tasks), last="")

        def show(d: Done) -> None:
            ok = d.row.measures.succeeded
            progress.update(bar, advance=1, last=f"{_where(d)}: {'ok' if ok else 'FAILED'}")
        outcome = execute(prepared, show)
    console.print(summary_table(outcome.summary, varied_columns(spec.axes)))
    out = outcome.out_dir
    if out is not None:
        console.print(f"wrote {out / 'sweep.csv'}, {out / 'summary.csv'}, {out / 'sweep.png'}")
    for d in outcome.crashed:
        what = (f"hit the wall-clock limit of {spec.run_timeout_s:g} s"
                if d.row.exit_code == TIMED_OUT else f"crashed (exit {d.row.exit_code})"
                + (f": {d.said}" if d.said else ""))
        console.print(f"[red]run {_where(d)} {what}[/]", markup=True, highlight=False)
    return 1 if outcome.crashed else 0

