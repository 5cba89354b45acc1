"""The Python API (``docs/api.md``): load a config, run it, read what it did.

``import swarm`` gives :func:`load_config`, :func:`run`, :class:`Result`, :func:`sweep` and
:class:`SweepTable` (re-exported
lazily by ``swarm/__init__.py``: importing the package stays cheap for the command
line). A run is the command line's run: :func:`run` in this process is ``swarm up
--in-process`` (the reference run, the same code and bus messages), ``distributed=True``
is ``swarm up`` itself, every role its own process on a Zenoh bus on 127.0.0.1, started
as a child of this one and waited for.

This is a public surface: the names here, their parameters and the fields of
:class:`Result` are documented in ``docs/api.md`` (every block there runs in the test
suite) and versioned with the package; a change to one is a change to that page.
"""

from __future__ import annotations

import sys
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from swarm.config import Config, ConfigError, config_toml, with_fault_overrides, with_law
from swarm.config import load_config as _load_config
from swarm.config import with_overrides as _with_overrides
from swarm.logs.export.table import RunTable, run_table, trajectory_table
from swarm.runner.result import Result as RunSummary
from swarm.runner.result import Robot, read_result
from swarm.runner.upchild import RAN_TO_THE_END, run_up_child

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["ConfigError", "Result", "RunTimeout", "SweepTable", "load_config", "run", "sweep"]

#: What a config may be given as: a TOML file's path, or one already loaded.
ConfigLike = str | Path | Config


def load_config(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Config:
    """The validated config of the TOML file at ``path``, with ``overrides`` (dotted keys,
    ``{"apf.k_att": 0.9, "followers.0.d": 1.5}``) applied and validated again; a
    :class:`ConfigError` (one line: file or ``overrides``, key, reason) otherwise."""
    return _with_overrides(_load_config(path), overrides, "overrides")


class RunTimeout(TimeoutError):
    """A run of :func:`run` that had not ended within its ``timeout_s`` and was stopped:
    ``timeout_s``, ``out_dir`` (its folder, kept if ``out`` or ``record`` asked for one:
    what it had logged, its processes' logs; else None) and ``launcher_pid`` (``swarm
    up``'s process, stopped and reaped; None for an in-process run)."""

    def __init__(self, message: str, timeout_s: float, out_dir: Path | None,
                 launcher_pid: int | None) -> None:
        super().__init__(message)
        self.timeout_s = timeout_s
        self.out_dir = out_dir
        self.launcher_pid = launcher_pid


@dataclass(frozen=True)
class Result:
    """What one run did: its ``result.json`` (:attr:`summary`) and every tick's poses.

    ``robot_ids`` are every robot that was in the run, in the order they came (the
    leader first, then the followers, then joiners as they joined); ``trajectory`` is
    ticks × robots × (x m, y m, θ rad) over them, NaN for a robot before it joined;
    ``commands`` the same × (v m/s, ω rad/s), what each controller sent for each tick
    (NaN: none). ``out_dir`` is the run's folder (None: nothing was written).
    """

    summary: RunSummary
    table: RunTable = field(repr=False)
    out_dir: Path | None = None

    # -- the outcome ----------------------------------------------------------------
    @property
    def succeeded(self) -> bool:
        """Converged (every robot on target, the stop rule), no collision, none parked."""
        return self.summary.succeeded

    @property
    def completed(self) -> bool:
        """Every robot met the stop rule before ``sim.max_time_s``."""
        return self.summary.completed

    @property
    def reason(self) -> str:
        """Why the run ended (``converged``, ``not converged after 600 s``, ...)."""
        return self.summary.reason

    @property
    def sim_time_s(self) -> float:
        """Simulated seconds the run lasted."""
        return self.summary.sim_time_s

    @property
    def metrics(self) -> dict[str, float | None]:
        """The config's own metrics (``[metrics] plugins``, docs/metrics.md) by name; a
        plug-in that failed is in ``summary.metric_errors`` instead."""
        return dict(self.summary.metrics or {})

    @property
    def robots(self) -> dict[str, Robot]:
        """Each robot's final pose and metrics (the paper's errors, settling time, IAE,
        path length, control effort), by id."""
        return {r.id: r for r in self.summary.robots}

    # -- the trajectory -------------------------------------------------------------
    @cached_property
    def robot_ids(self) -> tuple[str, ...]:
        """Every robot that was in the run, in the order they came."""
        return self.table.robots

    @cached_property
    def ticks(self) -> npt.NDArray[np.int64]:
        """The ticks of :attr:`trajectory`'s rows."""
        return np.unique(self.table.tick)

    @cached_property
    def times_s(self) -> npt.NDArray[np.float64]:
        """The simulated time (s) of each row of :attr:`trajectory`."""
        first = np.unique(self.table.tick, return_index=True)[1]
        return self.table.t[first]

    @cached_property
    def trajectory(self) -> npt.NDArray[np.float64]:
        """ticks × robots × (x m, y m, θ rad); NaN where a robot had not joined yet."""
        return self._grid(("x", "y", "theta"))

    @cached_property
    def commands(self) -> npt.NDArray[np.float64]:
        """ticks × robots × (v m/s, ω rad/s) sent for each tick; NaN where none was."""
        return self._grid(("v", "omega"))

    def _grid(self, names: tuple[str, ...]) -> npt.NDArray[np.float64]:
        t = self.table
        out = np.full((len(self.ticks), len(t.robots), len(names)), np.nan)
        rows = np.searchsorted(self.ticks, t.tick)
        for j, name in enumerate(names):
            out[rows, t.robot_code, j] = getattr(t, name)
        return out

    def to_frame(self) -> pd.DataFrame:
        """One row per robot per tick (``swarm log export --format parquet``'s table):
        t, tick, robot, x, y, theta, v, omega, distance_error_m, angle_error_rad.
        Needs pandas (``pip install 'swarm[parquet]'``)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("Result.to_frame needs pandas: pip install 'swarm[parquet]'"
                              ) from None
        columns = self.table.columns()
        frame = pd.DataFrame(columns)
        frame["robot"] = pd.Categorical(frame["robot"], categories=list(self.table.robots))
        return frame


def run(config: ConfigLike, *, seed: int | None = None, law: str | None = None,
        overrides: Mapping[str, Any] | None = None, distributed: bool = False,
        record: bool = False, out: str | Path | None = None,
        timeout_s: float | None = None) -> Result:
    """Run ``config`` (a path or a loaded :class:`Config`) and return its :class:`Result`.

    ``seed``: the run seed (default ``sim.seed``); ``law``: every follower's law (as
    ``swarm up --law``); ``overrides``: dotted keys set before the run (as ``--set``);
    ``distributed``: every role its own process on a Zenoh bus (``swarm up``) instead of
    this process (``swarm up --in-process``); ``record``: write ``run.mcap``; ``out``: the
    run's folder (``config.toml``, ``result.json``, ``run.mcap`` if recorded; default
    with ``record``: ``runs/<name>-<time>/``, without: nothing is written).
    ``timeout_s``: the wall-clock limit of the run (default: none); a run still going
    then is stopped (a distributed one as Ctrl-C stops ``swarm up``: every process, its
    log finished) and :class:`RunTimeout` raised.
    A bad config or argument is a :class:`ConfigError`; a run that does not converge
    is a :class:`Result` with ``succeeded`` False, not an error.
    """
    if timeout_s is not None and not timeout_s > 0:
        raise ConfigError(f"timeout_s: must be > 0 (got {timeout_s!r})")
    cfg, source = _config_of(config, seed, law, overrides)
    if distributed:
        return _run_distributed(cfg, config, seed, law, overrides, record, out, timeout_s)
    return _run_here(cfg, source, record, out, timeout_s)


def _config_of(config: ConfigLike, seed: int | None, law: str | None,
               overrides: Mapping[str, Any] | None) -> tuple[Config, str]:
    """The config to run, and what ``result.json`` calls it (the file, or ``<python>``)."""
    if isinstance(config, Config):
        cfg, source = config, "<python>"
    else:
        cfg, source = _load_config(config), str(config)
    cfg = with_fault_overrides(cfg, seed=seed)
    cfg = with_law(cfg, law, "law")
    return _with_overrides(cfg, overrides, "overrides"), source


def _run_here(cfg: Config, source: str, record: bool, out: str | Path | None,
              timeout_s: float | None = None) -> Result:
    """The in-process run (``swarm up --in-process``), files only if asked for."""
    from swarm.config import to_scenario
    from swarm.files import write_text_atomic
    from swarm.runner.inprocess import PastDeadline, run_in_process, wall_deadline
    from swarm.runner.options import check_out_dir
    from swarm.runner.outputs import RunContext, build_result, new_run_id, resolve_run_dir
    from swarm.runner.result import write_result
    from swarm.runner.up_inprocess import run_recorded

    out_dir = resolve_run_dir(str(out), cfg.name) if out is not None or record else None
    if out_dir is not None:
        check_out_dir(out_dir, force=False)
    sc = to_scenario(cfg)
    ctx = RunContext(cfg, sc, source, out_dir or Path(), cfg.sim.seed, new_run_id(cfg.name),
                     "in-process")
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        write_text_atomic(out_dir / "config.toml", config_toml(cfg))
    check = None if timeout_s is None else wall_deadline(timeout_s)
    try:
        if record:
            outcome = run_recorded(ctx, config_toml(cfg), check, None, keep_trajectory=True)
        else:
            outcome = run_in_process(sc, ctx.seed, progress=check, keep_trajectory=True)
    except PastDeadline:
        raise RunTimeout(f"the run had not ended within timeout_s = {timeout_s:g} s "
                         "(stopped)", float(timeout_s or 0.0), out_dir, None) from None
    summary = build_result(ctx, outcome.done, outcome.wall_time_s, outcome.events,
                           {"path": [list(p) for p in outcome.path],
                            "mcap": "run.mcap" if record else None})
    if out_dir is not None:
        write_result(out_dir / "result.json", summary)
    rec = outcome.trajectory.recorder
    table = trajectory_table(sc, rec.robot_ids, rec.ticks, rec.times_s, rec.array(),
                             rec.commands())
    return Result(summary, table, out_dir)


def _run_distributed(cfg: Config, config: ConfigLike, seed: int | None,
                     law: str | None, overrides: Mapping[str, Any] | None, record: bool,
                     out: str | Path | None, timeout_s: float | None = None) -> Result:
    """``swarm up`` as a child process; the trajectory from its log (a log is always
    written: into a temporary folder, gone after, when neither ``record`` nor ``out``).
    Bounded by ``timeout_s``, its output in files (:mod:`swarm.runner.upchild`)."""
    # a killed run's last processes may still be writing into it as it goes
    with tempfile.TemporaryDirectory(prefix="swarm-api-", ignore_cleanup_errors=True) as tmp:
        if isinstance(config, Config) or not Path(config).is_file():
            path = Path(tmp) / f"{cfg.name}.toml"
            path.write_text(config_toml(cfg), encoding="utf-8")
            args = [str(path)]
        else:
            args = [str(config), *_flags(seed, law, overrides)]
        out_dir = Path(out) if out is not None else Path(tmp) / "run"
        if out is None and record:
            from swarm.runner.outputs import resolve_run_dir
            out_dir = resolve_run_dir(None, cfg.name)
        kept = out is not None or record
        ended = run_up_child([sys.executable, "-m", "swarm.cli", "up", *args, "--out",
                              str(out_dir)], timeout_s, out_dir=out_dir if kept else None)
        if ended.timed_out:
            raise RunTimeout(f"swarm up had not ended within timeout_s = {timeout_s:g} s "
                             "(stopped)" + (f"; its folder: {out_dir}" if kept else ""),
                             float(timeout_s or 0.0), out_dir if kept else None, ended.pid)
        if ended.code not in RAN_TO_THE_END:
            raise ConfigError(ended.last_line or f"swarm up exited {ended.code}")
        summary = read_result(out_dir / "result.json")
        table = run_table(out_dir / "run.mcap")
    return Result(summary, table, out_dir if kept else None)


def _flags(seed: int | None, law: str | None, overrides: Mapping[str, Any] | None
           ) -> list[str]:
    """The ``swarm up`` flags of :func:`run`'s arguments."""
    import tomli_w

    flags = [] if seed is None else ["--seed", str(seed)]
    flags += [] if law is None else ["--law", law]
    for key, value in (overrides or {}).items():
        text = tomli_w.dumps({"v": value}).strip().removeprefix("v = ")
        flags += ["--set", f"{key}={text}"]
    return flags


# -- sweeps ---------------------------------------------------------------------------

@dataclass(frozen=True)
class SweepTable:
    """What a sweep did. ``rows``: one dict per run, in the grid's order (seeds inner):
    the value each run had of ``latency_s``, ``jitter_s``, ``dropout``, ``pose_noise_m``,
    ``law`` and ``preset``, one column per config key of the axes, then ``seed``,
    ``exit_code``, ``succeeded``, ``completed``, ``sim_time_s``, ``max_distance_error_m``
    and ``max_angle_error_rad`` (the worst follower's final error), ``follower_iae_m_s``
    (the mean over the followers of their IAE), ``collisions``, ``parked`` (robots held
    still: their process went or their law faulted), ``min_separation_m``,
    ``time_to_formation_s`` and ``reason`` (``swarm sweep``'s ``sweep.csv``).
    ``summary``: one dict per grid point, over its seeds (``summary.csv``). ``axes``:
    the columns the sweep varied. ``out_dir``: its folder (None: nothing was kept)."""

    rows: list[dict[str, Any]]
    summary: list[dict[str, Any]] = field(repr=False)
    axes: tuple[str, ...]
    out_dir: Path | None = None

    def to_frame(self) -> pd.DataFrame:
        """The rows as a pandas DataFrame (``pip install 'swarm[parquet]'``)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("SweepTable.to_frame needs pandas: pip install 'swarm[parquet]'"
                              ) from None
        return pd.DataFrame(self.rows)

    def to_csv(self, path: str | Path) -> None:
        """The rows as CSV (``sweep.csv``'s columns), written atomically."""
        from swarm.runner.sweep.table import write_csv

        write_csv(Path(path), self.rows)


def sweep(config: ConfigLike, axes: Mapping[str | tuple[str, ...], Sequence[Any]], *,
          seeds: int = 1, jobs: int = 1, distributed: bool = False,
          out: str | Path | None = None, run_timeout_s: float = 600.0,
          x: str | None = None) -> SweepTable:
    """Run ``config`` at every point of the grid the ``axes`` span, ``seeds`` seeds each
    (0..seeds-1), and return the :class:`SweepTable` (``swarm sweep``'s code path).

    ``axes``: name -> its values; a name is a built-in (``latency``, ``jitter``,
    ``dropout``, ``pose_noise``: numbers; ``law``, ``preset``: names) or a dotted config
    key (``"apf.k_att": [0.3, 0.9]``); a tuple of names -> tuples of their values, which
    move together. ``jobs``: runs at a time (in-process runs above one go to spawned
    worker processes: a script that asks for them needs ``if __name__ ==
    "__main__":``); ``distributed``: each run is ``swarm up``; ``out``: the folder for
    ``sweep.csv``, ``summary.csv``, ``sweep.png`` and every run's ``result.json`` (None:
    nothing is written); ``run_timeout_s``: the wall-clock limit of one run, a run past
    it is stopped and its row says so (``exit_code`` -1000); ``x``: the figure's x axis.
    Every point's config is checked before the first run: a bad axis, value, seeds or
    jobs is a :class:`ConfigError`.
    """
    from swarm.runner.sweep.axes import api_axes
    from swarm.runner.sweep.engine import SweepSpec, run_sweep
    from swarm.runner.sweep.grid import PYTHON_LABELS, axis_columns

    if isinstance(config, Config):
        cfg, source, file = config, "<python>", None
    else:
        cfg, source, file = _load_config(config), str(config), Path(config)
    spec = SweepSpec(cfg, source, tuple(api_axes(axes)), seeds=seeds, jobs=jobs,
                     in_process=not distributed, run_timeout_s=run_timeout_s,
                     out_dir=None if out is None else Path(out), config_file=file, x=x,
                     labels=PYTHON_LABELS)
    done = run_sweep(spec)
    return SweepTable([r.as_dict() for r in done.rows], done.summary,
                      tuple(axis_columns(done.axes)), done.out_dir)
