"""A sweep's rows (one a run), its summary (one a grid point, over the seeds), the CSV
files of both and the table ``swarm sweep`` prints.

A row's columns: the point's (:data:`~swarm.runner.sweep.grid.FIXED_COLUMNS`, the
value each run had, then one per config key of the axes), ``seed``, ``exit_code``,
then what the run's ``result.json`` says (:class:`Measures`).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from statistics import mean
from typing import Any

from rich.markup import escape
from rich.table import Table

from swarm.files import write_text_atomic
from swarm.runner.result import Result


@dataclass(frozen=True)
class Measures:
    """What one run did, from its ``result.json``. The worst follower errors are inf
    where a follower's error is not finite (null in the file), ``min_separation_m`` is
    inf where the run never had two robots (null), ``follower_iae_m_s`` is the mean over
    the followers of their ``iae_distance_m_s``, ``parked`` how many robots were held
    still (their process went, or their law faulted), ``first_collision`` the first
    contact (``f2–obstacle at 26.1 s``; empty: none); every figure is nan where the run
    left no result."""

    succeeded: bool
    completed: bool
    sim_time_s: float
    max_distance_error_m: float
    max_angle_error_rad: float
    follower_iae_m_s: float
    collisions: int
    first_collision: str
    parked: int
    min_separation_m: float
    time_to_formation_s: float
    reason: str


NO_RESULT = Measures(False, False, math.nan, math.nan, math.nan, math.nan, 0, "", 0,
                     math.nan, math.nan, "no result")


def _or(value: float | None, instead: float) -> float:
    """``value``, or ``instead`` where the file says null (0.0 is a value)."""
    return instead if value is None else value


def measure(r: Result | None) -> Measures:
    """The measures of a run's result (:data:`NO_RESULT`: none)."""
    if r is None:
        return NO_RESULT
    followers = r.followers
    dist = max((_or(x.distance_error_m, math.inf) for x in followers), default=0.0)
    ang = max((_or(x.angle_error_rad, math.inf) for x in followers), default=0.0)
    iae = [x.iae_distance_m_s for x in followers if x.iae_distance_m_s is not None]
    first = min(r.collisions, key=lambda c: c.tick, default=None)
    said = "" if first is None else f"{first.a}–{first.b} at {first.time_s:.1f} s"
    return Measures(r.succeeded, r.completed, r.sim_time_s, dist, ang,
                    mean(iae) if iae else math.nan, len(r.collisions), said, len(r.parked),
                    _or(r.min_separation_m, math.inf), _or(r.time_to_formation_s, math.nan),
                    r.reason)


@dataclass(frozen=True)
class RunRow:
    """One run of the grid: its point (index, columns), seed, exit code, measures."""

    point: int
    columns: tuple[tuple[str, Any], ...]
    seed: int
    exit_code: int
    measures: Measures

    def as_dict(self) -> dict[str, Any]:
        """The row as the CSV has it."""
        return {**dict(self.columns), "seed": self.seed, "exit_code": self.exit_code,
                **asdict(self.measures)}


#: The measure columns of a row, in the CSV's order.
MEASURE_COLUMNS = tuple(f.name for f in fields(Measures))


def _max_finite(values: list[float]) -> float:
    return max((v for v in values if math.isfinite(v)), default=math.nan)


def summarise(rows: Sequence[RunRow]) -> list[dict[str, Any]]:
    """One row per grid point (in the grid's order), over its seeds."""
    by_point: dict[int, list[RunRow]] = {}
    for r in sorted(rows, key=lambda r: (r.point, r.seed)):
        by_point.setdefault(r.point, []).append(r)
    out = []
    for group in by_point.values():
        m = [r.measures for r in group]
        formed = [x.time_to_formation_s for x in m if math.isfinite(x.time_to_formation_s)]
        iae = [x.follower_iae_m_s for x in m if math.isfinite(x.follower_iae_m_s)]
        out.append({
            **dict(group[0].columns), "runs": len(group),
            "succeeded": sum(x.succeeded for x in m),
            "completed": sum(x.completed for x in m),
            "collisions": sum(x.collisions for x in m),
            "parked": sum(x.parked for x in m),
            "max_distance_error_m": max(x.max_distance_error_m for x in m),
            "max_angle_error_rad": max(x.max_angle_error_rad for x in m),
            "mean_sim_time_s": mean(x.sim_time_s for x in m),
            "min_separation_m": min(x.min_separation_m for x in m),
            "formed": len(formed),
            "max_time_to_formation_s": _max_finite(formed),
            "mean_time_to_formation_s": mean(formed) if formed else math.nan,
            "mean_follower_iae_m_s": mean(iae) if iae else math.nan,
        })
    return out


def csv_text(rows: Sequence[dict[str, Any]]) -> str:
    """``rows`` (dicts of the same keys) as CSV."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(rows[0]) if rows else [],
                            lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return text.getvalue()


def write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    """``rows`` as CSV, written atomically."""
    write_text_atomic(path, csv_text(rows))


def summary_table(summary: Sequence[dict[str, Any]], varied: Sequence[str]) -> Table:
    """The summary as a rich table: the columns the sweep varies, then the outcome."""
    t = Table(title="sweep: worst follower error over seeds")
    heads = [*varied, "succeeded", "completed", "collisions", "max dist err m",
             "max angle err rad", "mean time s", "IAE m·s", "min sep m"]
    for col in heads:
        t.add_column(col, justify="right")
    for s in summary:
        bad = not s["max_distance_error_m"] <= 0.1 or s["collisions"] \
            or s["succeeded"] < s["runs"]
        style = "red" if bad else "green"
        t.add_row(*(_show(s[c]) for c in varied),
                  f"[{style}]{s['succeeded']}/{s['runs']}[/]", f"{s['completed']}/{s['runs']}",
                  str(s["collisions"]), f"{s['max_distance_error_m']:.4f}",
                  f"{s['max_angle_error_rad']:.4f}", f"{s['mean_sim_time_s']:.1f}",
                  f"{s['mean_follower_iae_m_s']:.1f}", f"{s['min_separation_m']:.2f}")
    return t


def _show(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else escape(str(value))
