"""One run of a sweep's point, and all of them, ``jobs`` at a time.

An in-process point is ``swarm up --in-process --no-record``'s run, called here: in
this process when one run goes at a time, else in a pool of worker processes (the
run is CPU-bound, so threads would take turns). The workers are *spawned*, never
forked: the caller may hold a zenoh session, which must not be forked, and a spawned
worker shares nothing with it (an in-process run opens no session of its own). A
distributed point is ``swarm up`` itself, a child process started with the point's
flags, waited for on a thread.

A run that takes longer than the wall-clock limit is stopped and reported
(:data:`TIMED_OUT`): a child is stopped as Ctrl-C stops it (killed if it has not ended
30 s later: :mod:`swarm.runner.upchild`), its nodes with it; an in-process run
checks the limit after every tick. A run that raises is reported with its last words
(:data:`RAISED`), as a child's one-line error is: neither stops the sweep.
"""

from __future__ import annotations

import multiprocessing
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swarm.config import Config, ConfigError, config_toml, to_scenario, with_fault_overrides
from swarm.files import write_text_atomic
from swarm.runner.result import Result, read_result
from swarm.runner.sweep.axes import BUILTINS
from swarm.runner.sweep.grid import Point, toml_value
from swarm.runner.sweep.table import Measures, RunRow, measure
from swarm.runner.upchild import RAN_TO_THE_END, UpExit, run_up_child

#: The exit code a row records for a run stopped at the wall-clock limit.
TIMED_OUT = -1000
#: The exit code a row records for an in-process run that raised (its worker died).
RAISED = -1001
#: The exit code a row records for a ``swarm up`` that exited 0 or 1 (a run's own
#: outcome) but left no ``result.json``: it ended before its run could (seen once in a
#: loaded suite, its words then lost: they are the row's now).
NO_RESULT = -1002


@dataclass(frozen=True)
class Task:
    """One run: its point, the point's row columns and config, the seed, and its folder
    (None: nothing is written; in-process runs only)."""

    point: Point
    columns: tuple[tuple[str, Any], ...]
    config: Config
    seed: int
    run_dir: Path | None


@dataclass(frozen=True)
class Done:
    """A finished run: its task, its row, and what a run that crashed last said."""

    task: Task
    row: RunRow
    said: str | None = None


@dataclass(frozen=True)
class Plan:
    """How the runs go: in-process or distributed, how many at a time, the wall-clock
    limit of one (s), what ``result.json`` calls the config, and the config file a
    distributed run is given."""

    in_process: bool
    jobs: int
    run_timeout_s: float
    source: str
    config_file: Path | None = None


def _done(task: Task, code: int, measures: Measures, said: str | None = None) -> Done:
    return Done(task, RunRow(task.point.index, task.columns, task.seed, code, measures), said)


def run_here(task: Task, plan: Plan) -> Done:
    """The in-process run of ``task`` (``config.toml`` and ``result.json`` in its folder,
    if it has one)."""
    from swarm.runner.inprocess import PastDeadline, run_in_process, wall_deadline
    from swarm.runner.options import check_out_dir, clear_earlier_run
    from swarm.runner.outputs import RunContext, build_result, new_run_id
    from swarm.runner.result import write_result

    try:
        cfg = with_fault_overrides(task.config, seed=task.seed)
        out = task.run_dir
        if out is not None:
            check_out_dir(out, force=True)  # the sweep owns its folder
            clear_earlier_run(out)
            write_text_atomic(out / "config.toml", config_toml(cfg))
        sc = to_scenario(cfg)
        ctx = RunContext(cfg, sc, plan.source, out or Path(), cfg.sim.seed,
                         new_run_id(cfg.name), "in-process")
        outcome = run_in_process(sc, ctx.seed, progress=wall_deadline(plan.run_timeout_s),
                                 keep_trajectory=False)
        result = build_result(ctx, outcome.done, outcome.wall_time_s, outcome.events,
                              {"path": [list(p) for p in outcome.path], "mcap": None})
        if out is not None:
            write_result(out / "result.json", result)
    except PastDeadline:
        return _done(task, TIMED_OUT, measure(None))
    except (ConfigError, OSError) as exc:  # what swarm up would say in one line, exit 2
        return _done(task, 2, measure(None), f"swarm: error: {exc}")
    except Exception as exc:  # a defect or a law's: the sweep goes on, and says so
        return _done(task, RAISED, measure(None), f"{type(exc).__name__}: {exc}")
    return _done(task, 0 if result.succeeded else 1, measure(result))


def up_flags(point: Point, seed: int) -> list[str]:
    """The ``swarm up`` flags of a point and seed."""
    flags = []
    for name, value in point.settings:
        builtin = BUILTINS.get(name)
        if builtin is not None:
            flags += [builtin.flag, str(value)]
        else:
            flags += ["--set", f"{name}={toml_value(value)}"]
    return [*flags, "--seed", str(seed)]


def run_child(task: Task, plan: Plan) -> Done:
    """``swarm up CONFIG FLAGS`` of ``task`` as a child process (distributed, no log)."""
    assert task.run_dir is not None and plan.config_file is not None
    cmd = [sys.executable, "-m", "swarm.cli", "up", str(plan.config_file),
           *up_flags(task.point, task.seed), "--out", str(task.run_dir), "--force",
           "--no-record"]
    # stopped at the limit (its processes' stacks in its logs first), no orphan
    ended = run_up_child(cmd, plan.run_timeout_s, out_dir=task.run_dir)
    if ended.timed_out:
        return _done(task, TIMED_OUT, read_measures(task.run_dir))
    code, said = child_outcome(ended, (task.run_dir / "result.json").is_file())
    return _done(task, code, read_measures(task.run_dir), said)


def child_outcome(ended: UpExit, has_result: bool) -> tuple[int, str | None]:
    """A finished child's row code and what it said, if the row is to show it: a run's
    own outcome (0, 1: :data:`RAN_TO_THE_END`) only with its ``result.json``, else
    :data:`NO_RESULT` with its exit code and last words; any other code with them."""
    said = ended.last_line or "(nothing on stderr)"
    if ended.code not in RAN_TO_THE_END:
        return ended.code, said
    if not has_result:
        return NO_RESULT, f"exit {ended.code} without a result.json: {said}"
    return ended.code, None


def read_measures(run_dir: Path) -> Measures:
    """The measures of the run whose folder is ``run_dir`` (none: no readable result)."""
    result: Result | None
    try:
        result = read_result(run_dir / "result.json")
    except (OSError, ValueError):
        result = None
    return measure(result)


def run_all(tasks: Sequence[Task], plan: Plan, on_done: Callable[[Done], None]
            ) -> list[Done]:
    """Run every task, ``plan.jobs`` at a time; ``on_done`` is called as each ends."""
    if plan.in_process and plan.jobs == 1:
        out = []
        for task in tasks:
            out.append(run_here(task, plan))
            on_done(out[-1])
        return out
    pool: ProcessPoolExecutor | ThreadPoolExecutor
    if plan.in_process:
        pool = ProcessPoolExecutor(plan.jobs, mp_context=multiprocessing.get_context("spawn"))
    else:
        pool = ThreadPoolExecutor(plan.jobs)
    work = run_here if plan.in_process else run_child
    try:
        futures: dict[Future[Done], Task] = {pool.submit(work, t, plan): t for t in tasks}
        done = []
        for fut in as_completed(futures):
            done.append(_collect(fut, futures[fut]))
            on_done(done[-1])
        return done
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _collect(fut: Future[Done], task: Task) -> Done:
    """A future's run, or the row of one whose worker process died under it."""
    try:
        return fut.result()
    except Exception as exc:  # BrokenProcessPool: the worker exited (a law's os._exit, a crash)
        return _done(task, RAISED, measure(None), f"its worker process died: {exc}")
