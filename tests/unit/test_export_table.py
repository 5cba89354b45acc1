"""The export table (swarm/logs/export/table.py): a row per robot per tick, the same from
every log layout (today's, and layout 1 per robot and per tick), checked against the log
read with plain mcap and msgpack; the CSV made from it is the CSV of the code before it,
byte for byte."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from swarm.cli import main
from swarm.config import to_scenario
from swarm.logs.export.csv import csv_text, export_csv
from swarm.logs.export.table import COLUMNS, run_table
from swarm.model.formation import robot_errors
from tests.unit.runlogs import LAYOUTS, exp7_doc, rewrite_schema, source_rows, write_log


def _holes(leaf: str, t: float) -> bool:
    """Leave f1's commands (per robot) or every command (per tick) of 0.5 ≤ t < 1 s out."""
    return leaf in ("cmd/f1", "cmds") and 0.5 <= t < 1.0


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """exp7 for 3 s with faults and a joiner at 1 s, logged in every layout, each with
    and without holes."""
    base = tmp_path_factory.mktemp("table")
    out = {}
    for layout in LAYOUTS:
        doc = exp7_doc(3.0, per_tick=layout == "per_tick", dropout=0.2, latency_s=0.1)
        out[layout] = write_log(base / f"{layout}.mcap", doc, layout=layout)
        out[layout + "_holes"] = write_log(base / f"{layout}_holes.mcap", doc, drop=_holes,
                                           layout=layout)
    return out


@pytest.mark.parametrize("layout", LAYOUTS[1:])
def test_every_layout_gives_the_same_table(logs, layout):
    a, b = run_table(logs["layout3"]), run_table(logs[layout])
    assert a.robots == b.robots == ("leader", "f1", "f2", "f3", "f4", "late")
    for name, _unit in COLUMNS:
        x, y = a.columns()[name], b.columns()[name]
        assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), name
    assert np.array_equal(a.has_cmd, b.has_cmd) and np.array_equal(a.has_error, b.has_error)


@pytest.mark.parametrize("layout", [*LAYOUTS, *(f"{lay}_holes" for lay in LAYOUTS)])
def test_the_table_is_every_clocks_poses_with_the_logged_commands(logs, layout):
    clocks, commands = source_rows(logs[layout])
    table = run_table(logs[layout])
    expected = [(tick, t, robot, *pose) for tick, t, poses in clocks
                for robot, pose in poses.items()]
    assert table.rows == len(expected) == 61 * 5 + 41  # the joiner from t = 1 s
    got = zip(table.tick.tolist(), table.t.tolist(), table.robot.tolist(), table.x.tolist(),
              table.y.tolist(), table.theta.tolist(), strict=True)
    assert list(got) == expected  # bit for bit, in the log's order
    for i, (tick, _t, robot, *_pose) in enumerate(expected):
        cmd = commands.get((robot, tick))
        assert bool(table.has_cmd[i]) == (cmd is not None)
        if cmd is None:
            assert math.isnan(table.v[i]) and math.isnan(table.omega[i])
        else:
            assert (table.v[i], table.omega[i]) == cmd
    missing = int((~table.has_cmd).sum())
    assert missing == {"per_robot_holes": 10, "per_tick_holes": 50, "layout2_holes": 50,
                       "layout3_holes": 50}.get(layout, 0)


def test_the_errors_are_the_papers_metrics_of_each_tick(logs):
    from swarm.logs.reader import RunLog

    table = run_table(logs["per_robot"])
    with RunLog(logs["per_robot"]) as log:
        cfg = log.config()
        slots = log.slots(cfg)
    goal = to_scenario(cfg).leader_goal
    clocks, _ = source_rows(logs["per_robot"])
    i = 0
    for _tick, _t, poses in clocks:
        errors = robot_errors(goal, poses, slots)
        for robot in poses:
            assert (table.distance_error_m[i], table.angle_error_rad[i]) == errors[robot]
            i += 1
    assert table.has_error.all()


#: SHA-256 of the CSV that main's export_csv (before the table) wrote for these logs
#: (layout 2's holes are layout 1's per tick: every command of 0.5 ≤ t < 1 s).
CSV_DIGESTS = {
    "per_robot_holes": "c751c74fa4e95abcc0848f35098d2d2a9071595d0b3a9f391169435302ad01c2",
    "per_tick_holes": "0c6e3fad706f04f552a30fc648564f8e2c0fb2d5d2baec3ff2f8a1cc63c58058",
    "layout2_holes": "0c6e3fad706f04f552a30fc648564f8e2c0fb2d5d2baec3ff2f8a1cc63c58058",
    "layout3_holes": "0c6e3fad706f04f552a30fc648564f8e2c0fb2d5d2baec3ff2f8a1cc63c58058"}


@pytest.mark.parametrize("layout", sorted(CSV_DIGESTS))
def test_the_csv_is_byte_for_byte_what_it_was(logs, layout, tmp_path):
    out, rows = export_csv(logs[layout], tmp_path / "x.csv")
    data = out.read_bytes()
    assert hashlib.sha256(data).hexdigest() == CSV_DIGESTS[layout]
    assert rows == 346 and data.count(b",,,,") == 0
    table = run_table(logs[layout])
    assert data.count(b",,") == int((~table.has_cmd).sum())  # a hole: v and ω empty
    assert csv_text(table).encode() == data


def test_a_log_of_a_newer_schema_is_one_line_and_nothing_is_written(logs, tmp_path, capsys):
    newer = rewrite_schema(logs["per_robot"], tmp_path / "newer.mcap", 2)
    with pytest.raises(ValueError, match=r"its payloads are of schema 2 \(swarm 0\.1\.0\); "
                                         r"this swarm reads schema 1"):
        run_table(newer)
    for fmt in ("csv", "parquet", "ros2"):
        rc = main(["log", "export", str(newer), "--format", fmt, "-o", str(tmp_path / fmt)])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and len(err.splitlines()) == 1, err
        assert err.startswith(f"swarm: error: {newer}: its payloads are of schema 2"), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["newer.mcap"]


def test_an_unknown_format_is_one_line(logs, tmp_path, capsys):
    rc = main(["log", "export", str(logs["per_robot"]), "--format", "xlsx"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err == "swarm: error: --format: 'xlsx' is no format (csv, parquet, ros2)"
