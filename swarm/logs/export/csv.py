"""``swarm log export FILE --format csv``: the run's table (:mod:`.table`) as CSV.

Columns: ``t`` (s), ``tick``, ``robot``, ``x``, ``y`` (m), ``theta`` (rad) from the
tick's clock; ``v`` (m/s), ``omega`` (rad/s): the command the robot's controller
sent for that tick (empty if none was logged); ``distance_error_m``,
``angle_error_rad``: the paper's metrics (leader: to its goal pose; follower: to
its slot), as ``swarm log plot`` draws them (empty where unknown).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import numpy.typing as npt

from swarm.files import write_text_atomic
from swarm.logs.export.table import COLUMNS, RunTable, run_table


def export_csv(path: Path, out: Path | None = None) -> tuple[Path, int]:
    """Write the CSV (atomically) next to the log, or to ``out``; (its path, rows)."""
    out = out or path.with_suffix(".csv")
    if out.resolve() == path.resolve():
        raise ValueError(f"-o: {out} is the log itself; give another file")
    table = run_table(path)
    write_text_atomic(out, csv_text(table))
    return out, table.rows


def csv_text(table: RunTable) -> str:
    """The table as CSV text: a header of :data:`COLUMNS`, a row per robot per tick,
    each float as Python writes it (``repr``: it reads back bit for bit)."""
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(name for name, _unit in COLUMNS)
    robot = table.robot.tolist()
    v, omega = _blank(table.v.tolist(), table.has_cmd), _blank(table.omega.tolist(),
                                                               table.has_cmd)
    dist = _blank(table.distance_error_m.tolist(), table.has_error)
    ang = _blank(table.angle_error_rad.tolist(), table.has_error)
    writer.writerows(zip(table.t.tolist(), table.tick.tolist(), robot, table.x.tolist(),
                         table.y.tolist(), table.theta.tolist(), v, omega, dist, ang,
                         strict=True))
    return text.getvalue()


def _blank(values: list[float], known: npt.NDArray[np.bool_]) -> list[float | str]:
    """``values`` with an empty field where not ``known``."""
    return [v if k else "" for v, k in zip(values, known.tolist(), strict=True)]
