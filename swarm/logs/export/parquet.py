"""``swarm log export FILE --format parquet``: the run's table (:mod:`.table`) as Parquet.

One row per robot per tick with typed columns: ``t`` float64 (s), ``tick`` int64,
``robot`` dictionary-encoded string (pandas: category), ``x``, ``y``, ``theta``,
``v``, ``omega``, ``distance_error_m``, ``angle_error_rad`` float64, null where the
CSV leaves a field empty; each field's unit in its field metadata (``unit``). The
file's key-value metadata holds the run's: ``swarm.run``, ``swarm.seed``,
``swarm.version``, ``swarm.host``, ``swarm.config_path``, ``swarm.log_layout`` (the
log's ``swarm`` record), ``swarm.config`` (the effective config, TOML) and
``swarm.table_version``.

Needs the ``parquet`` extra (pyarrow).
"""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from swarm.files import write_file_atomic
from swarm.logs.export.table import COLUMNS, RunTable, run_metadata, run_table


def export_parquet(path: Path, out: Path) -> tuple[Path, int]:
    """Write the Parquet file ``out`` (atomically); (its path, rows)."""
    table = arrow_table(run_table(path))
    write_file_atomic(out, lambda tmp: pq.write_table(table, tmp))
    return out, table.num_rows


def arrow_table(table: RunTable) -> pa.Table:
    """The table as a pyarrow Table, with its units and the run's metadata."""
    robot = pa.DictionaryArray.from_arrays(pa.array(table.robot_code, pa.int32()),
                                           pa.array(table.robots, pa.string()))
    arrays = {"t": pa.array(table.t), "tick": pa.array(table.tick), "robot": robot,
              "x": pa.array(table.x), "y": pa.array(table.y), "theta": pa.array(table.theta),
              "v": pa.array(table.v, mask=~table.has_cmd),
              "omega": pa.array(table.omega, mask=~table.has_cmd),
              "distance_error_m": pa.array(table.distance_error_m, mask=~table.has_error),
              "angle_error_rad": pa.array(table.angle_error_rad, mask=~table.has_error)}
    fields = [pa.field(name, arrays[name].type, metadata={"unit": unit} if unit else None)
              for name, unit in COLUMNS]
    return pa.Table.from_arrays([arrays[name] for name, _ in COLUMNS],
                                schema=pa.schema(fields, metadata=run_metadata(table)))
