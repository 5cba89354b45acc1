"""``swarm sweep``: how much network can the formation controller take?

Runs ``swarm up`` (distributed, ``--rate max``; or ``--in-process``, which gives
the same poses bit for bit) over a grid of latency × dropout × seeds, shows
progress, and writes ``sweep.csv`` (one row a run), ``summary.csv`` (one row
per grid point, over the seeds), a rich table and ``sweep.png``.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path
from statistics import mean
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from swarm.config import ConfigError, load_config
from swarm.files import write_text_atomic
from swarm.runner.result import read_result


def parse_list(flag: str, text: str, lo: float, hi: float) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"{flag}: expected comma-separated numbers (got {text!r})") from None
    if not values or any(not (lo <= v <= hi and math.isfinite(v)) for v in values):
        raise ConfigError(f"{flag}: every value must be in [{lo}, {hi}] (got {text!r})")
    return values


#: The exit code a row records for a run stopped at the wall-clock limit.
TIMED_OUT = -1000


@dataclass(frozen=True)
class SweepOptions:
    """A sweep: the config, the grid (latencies s, dropout probabilities, seeds
    0..seeds-1, and the σ (m) of the noise on the positions the controllers see),
    runs at a time, the output folder, in-process or distributed, the wall-clock
    limit of one run (s: a run that hits it is stopped and reported), and the preset
    (None: the config's)."""

    config: str
    latencies: list[float]
    dropouts: list[float]
    seeds: int
    jobs: int
    out_dir: Path
    in_process: bool
    run_timeout_s: float = 600.0
    pose_noises: tuple[float, ...] | None = None  # None: the config's own [noise]
    preset: str | None = None


@dataclass
class RunRow:
    """One run of the grid, from its exit code and ``result.json``. The worst follower
    errors are inf where a follower's error is not finite (null in the file), and
    ``min_separation_m`` is inf where the run never had two robots (null); every figure
    is nan where the run left no readable result."""

    latency_s: float
    dropout: float
    pose_noise_m: float
    seed: int
    exit_code: int
    completed: bool
    sim_time_s: float
    max_distance_error_m: float
    max_angle_error_rad: float
    collisions: int
    min_separation_m: float
    time_to_formation_s: float


def _or(value: float | None, instead: float) -> float:
    """``value``, or ``instead`` where the file says null (0.0 is a value)."""
    return instead if value is None else value


def _row(latency: float, dropout: float, noise: float, seed: int, code: int, out: Path
         ) -> RunRow:
    try:
        r = read_result(out / "result.json")
    except (OSError, ValueError):
        return RunRow(latency, dropout, noise, seed, code, False, math.nan, math.nan, math.nan,
                      0, math.nan, math.nan)
    followers = r.followers
    dist = max((_or(x.distance_error_m, math.inf) for x in followers), default=0.0)
    ang = max((_or(x.angle_error_rad, math.inf) for x in followers), default=0.0)
    return RunRow(latency, dropout, noise, seed, code, r.completed, r.sim_time_s,
                  dist, ang, len(r.collisions), _or(r.min_separation_m, math.inf),
                  _or(r.time_to_formation_s, math.nan))


def run_sweep(opts: SweepOptions, console: Console) -> int:
    """Run the grid, write the CSVs and figure, print the table; exit code 1 if a run
    crashed."""
    config, jobs, out_dir, in_process = opts.config, opts.jobs, opts.out_dir, opts.in_process
    noises: tuple[float | None, ...] = opts.pose_noises or (None,)
    own_noise = load_config(config).noise.pose_sigma_m  # what a run without the axis has
    out_dir.mkdir(parents=True, exist_ok=True)
    grid = list(itertools.product(opts.latencies, opts.dropouts, noises, range(opts.seeds)))
    rows: list[RunRow] = []
    why: dict[tuple[float, float, float, int], str] = {}  # a crashed run's last words

    def one(latency: float, dropout: float, noise: float | None, seed: int) -> RunRow:
        tag = "" if noise is None else f"-noise{noise:g}"
        run_dir = out_dir / "runs" / f"lat{latency:g}-drop{dropout:g}{tag}-seed{seed}"
        cmd = [sys.executable, "-m", "swarm.cli", "up", config, "--latency", str(latency),
               "--dropout", str(dropout), "--seed", str(seed), "--out", str(run_dir),
               "--force"]  # the sweep owns its folder
        cmd += [] if noise is None else ["--pose-noise", str(noise)]
        cmd += ["--in-process"] if in_process else ["--no-record"]
        cmd += ["--preset", opts.preset] if opts.preset else []
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True,
                                  timeout=opts.run_timeout_s)
        except subprocess.TimeoutExpired:  # killed; its nodes die with it (no orphan)
            return _row(latency, dropout, own_noise if noise is None else noise, seed,
                        TIMED_OUT, run_dir)
        row = _row(latency, dropout, own_noise if noise is None else noise, seed,
                   proc.returncode, run_dir)
        if proc.returncode not in (0, 1):
            lines = proc.stderr.strip().splitlines()
            why[(row.latency_s, row.dropout, row.pose_noise_m, seed)] = \
                lines[-1] if lines else "(nothing on stderr)"
        return row

    with Progress(TextColumn("[bold]sweep"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("{task.fields[last]}"), TimeElapsedColumn(),
                  console=console) as progress:
        task = progress.add_task("sweep", total=len(grid), last="")
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            futures = [pool.submit(one, *point) for point in grid]
            for fut in as_completed(futures):
                row = fut.result()
                rows.append(row)
                progress.update(task, advance=1, last=(
                    f"latency {row.latency_s:g} s, dropout {row.dropout:g}, pose noise "
                    f"{row.pose_noise_m:g} m, seed {row.seed}: "
                    + ("ok" if row.completed and not row.collisions else "FAILED")))
    rows.sort(key=lambda r: (r.latency_s, r.dropout, r.pose_noise_m, r.seed))
    write_csv(out_dir / "sweep.csv", [asdict(r) for r in rows])
    summary = summarise(rows)
    write_csv(out_dir / "summary.csv", summary)
    console.print(summary_table(summary))
    plot_sweep(summary, out_dir / "sweep.png", Path(config).stem)
    console.print(f"wrote {out_dir / 'sweep.csv'}, {out_dir / 'summary.csv'}, "
                  f"{out_dir / 'sweep.png'}")
    crashed = [r for r in rows if r.exit_code not in (0, 1)]
    for r in crashed:
        said = why.get((r.latency_s, r.dropout, r.pose_noise_m, r.seed))
        what = (f"hit the wall-clock limit of {opts.run_timeout_s:g} s"
                if r.exit_code == TIMED_OUT else f"crashed (exit {r.exit_code})"
                + (f": {said}" if said else ""))
        console.print(f"[red]run latency {r.latency_s} dropout {r.dropout} seed {r.seed} "
                      f"{what}[/]")
    return 1 if crashed else 0


def summarise(rows: list[RunRow]) -> list[dict[str, Any]]:
    out = []
    key = lambda r: (r.latency_s, r.dropout, r.pose_noise_m)  # noqa: E731
    for (lat, drop, noise), group in itertools.groupby(sorted(rows, key=key), key=key):
        g = list(group)
        done = [r for r in g if r.completed]
        out.append({
            "latency_s": lat, "dropout": drop, "pose_noise_m": noise, "runs": len(g),
            "completed": len(done),
            "collisions": sum(r.collisions for r in g),
            "max_distance_error_m": max(r.max_distance_error_m for r in g),
            "max_angle_error_rad": max(r.max_angle_error_rad for r in g),
            "mean_sim_time_s": mean(r.sim_time_s for r in g),
            "min_separation_m": min(r.min_separation_m for r in g),
            "formed": sum(math.isfinite(r.time_to_formation_s) for r in g),
            "max_time_to_formation_s": max((r.time_to_formation_s for r in g
                                            if math.isfinite(r.time_to_formation_s)),
                                           default=math.nan),
        })
    return out


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """``rows`` as CSV, written atomically."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(path, text.getvalue())


def summary_table(summary: list[dict[str, Any]]) -> Table:
    t = Table(title="sweep: worst follower error over seeds")
    for col in ("latency s", "dropout", "noise m", "completed", "collisions",
                "max dist err m", "max angle err rad", "mean time s", "min sep m"):
        t.add_column(col, justify="right")
    for s in summary:
        bad = s["max_distance_error_m"] > 0.1 or s["collisions"] or s["completed"] < s["runs"]
        style = "red" if bad else "green"
        t.add_row(f"{s['latency_s']:g}", f"{s['dropout']:g}", f"{s['pose_noise_m']:g}",
                  f"[{style}]{s['completed']}/{s['runs']}[/]", str(s["collisions"]),
                  f"{s['max_distance_error_m']:.4f}", f"{s['max_angle_error_rad']:.4f}",
                  f"{s['mean_sim_time_s']:.1f}", f"{s['min_separation_m']:.2f}")
    return t


def plot_sweep(summary: list[dict[str, Any]], path: Path, name: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_noise = len({s["pose_noise_m"] for s in summary}) > len({s["latency_s"] for s in summary})
    x_key, x_label = (("pose_noise_m", "σ of the pose noise the controllers see (m)")
                      if by_noise else ("latency_s", "latency (simulated s)"))
    line_keys = sorted({(s["dropout"], s["latency_s"] if by_noise else s["pose_noise_m"])
                        for s in summary})
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    for drop, other in line_keys:
        other_key = "latency_s" if by_noise else "pose_noise_m"
        pts = sorted((s for s in summary if s["dropout"] == drop and s[other_key] == other),
                     key=lambda s: s[x_key])
        lat = [s[x_key] for s in pts]
        label = f"dropout {drop:g}" + (f", {other_key.split('_')[0]} {other:g}"
                                       if len({k[1] for k in line_keys}) > 1 else "")
        axes[0].plot(lat, [s["max_distance_error_m"] for s in pts], "o-", label=label)
        axes[1].plot(lat, [s["mean_sim_time_s"] for s in pts], "o-", label=label)
        axes[2].plot(lat, [s["collisions"] for s in pts], "o-", label=label)
    axes[0].axhline(0.1, color="grey", ls="--", lw=1, label="paper's 0.1 m")
    axes[0].set_ylabel("worst final follower distance error (m)")
    axes[0].set_yscale("symlog", linthresh=0.01)
    axes[0].set_ylim(bottom=0)
    axes[1].set_ylabel("mean completion time (simulated s)")
    axes[2].set_ylabel("collisions (all seeds)")
    for ax in axes:
        ax.set_xlabel(x_label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{name}: formation under " + ("pose noise" if by_noise
                                                 else "network faults"))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
