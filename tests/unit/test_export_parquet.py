"""``swarm log export --format parquet``: the table read back by pandas, typed, with the
run's metadata in the file; without pyarrow, one line naming the extra."""

from __future__ import annotations

import sys

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from swarm.cli import main
from swarm.logs.export.table import run_table
from tests.unit.runlogs import exp7_doc, write_log


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    """exp7 for 3 s, a joiner at 1 s, f1's commands of 0.5 ≤ t < 1 s left out (a log of
    layout 1, per robot: today's would leave every robot's out)."""
    return write_log(tmp_path_factory.mktemp("parquet") / "run.mcap", exp7_doc(3.0),
                     drop=lambda leaf, t: leaf == "cmd/f1" and 0.5 <= t < 1.0,
                     layout="per_robot")


def test_pandas_reads_the_table_typed_with_nulls_where_no_command(log, tmp_path, capsys):
    out = tmp_path / "run.parquet"
    assert main(["log", "export", str(log), "--format", "parquet", "-o", str(out)]) == 0
    assert "(346 rows)" in capsys.readouterr().out  # (rich wraps the line at 80)
    frame = pd.read_parquet(out)
    assert list(frame.columns) == ["t", "tick", "robot", "x", "y", "theta", "v", "omega",
                                   "distance_error_m", "angle_error_rad"]
    assert {c: str(frame[c].dtype) for c in ("t", "tick", "robot", "v")} == {
        "t": "float64", "tick": "int64", "robot": "category", "v": "float64"}
    table = run_table(log)
    for name, column in table.columns().items():
        got = frame[name].to_numpy(dtype=object if name == "robot" else column.dtype)
        assert np.array_equal(got, column, equal_nan=column.dtype.kind == "f"), name
    holes = frame[frame["v"].isna()]
    assert len(holes) == 10 and set(holes["robot"]) == {"f1"}
    assert holes["tick"].tolist() == list(range(10, 20))
    assert frame.loc[frame["robot"] == "late", "tick"].min() == 20  # joined at t = 1 s


def test_the_file_carries_the_runs_metadata_and_units(log, tmp_path):
    out = tmp_path / "run.parquet"
    assert main(["log", "export", str(log), "--format", "parquet", "-o", str(out)]) == 0
    schema = pq.read_schema(out)
    meta = {k.decode(): v.decode() for k, v in schema.metadata.items()}
    assert meta["swarm.run"] == "test-1-abcdef" and meta["swarm.seed"] == "0"
    assert meta["swarm.table_version"] == "1" and 'name = "exp7"' in meta["swarm.config"]
    assert schema.field("x").metadata == {b"unit": b"m"}
    assert schema.field("omega").metadata == {b"unit": b"rad/s"}
    assert schema.field("robot").metadata is None


def test_the_default_output_is_beside_the_log_and_a_file_is_replaced(log, tmp_path):
    copy = tmp_path / "r.mcap"
    copy.write_bytes(log.read_bytes())
    (tmp_path / "r.parquet").write_text("old")
    assert main(["log", "export", str(copy), "--format", "parquet"]) == 0
    assert len(pd.read_parquet(tmp_path / "r.parquet")) == 346
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.mcap", "r.parquet"]


def test_without_pyarrow_it_is_one_line_naming_the_extra(log, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow now fails
    rc = main(["log", "export", str(log), "--format", "parquet", "-o", str(tmp_path / "p")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err == ("swarm: error: --format: parquet needs pyarrow: "
                               "pip install 'swarm[parquet]'")
    assert list(tmp_path.iterdir()) == []


def test_a_failed_write_leaves_nothing(log, tmp_path, monkeypatch):
    def broken(table, where):
        where.write_bytes(b"PAR1 half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pq, "write_table", broken)
    with pytest.raises(OSError, match="No space"):
        main(["log", "export", str(log), "--format", "parquet", "-o", str(tmp_path / "p")])
    assert list(tmp_path.iterdir()) == []
