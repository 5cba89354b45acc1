"""Logs people can use: info, cat, plot, recover, Foxglove channels, read back with mcap."""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import time
from collections import defaultdict

import jsonschema
import pytest
from mcap.reader import make_reader

from swarm.logs.plot import plot_run
from swarm.logs.reader import RunLog, iter_messages, scan
from swarm.logs.writer import FLUSH_EVERY_S
from tests.conftest import CONFIGS, EXPERIMENTS
from tests.integration.helpers import (
    NEAR_GOAL,
    config_variant,
    kill_if_running,
    load_result,
    run_swarm,
    start_swarm,
)
from tests.tiers import liveness_s
from tests.unit.test_foxglove import to_sdk


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """In-process logs of all seven experiments (same bytes as distributed ones), made
    by ``swarm up --in-process`` in this process: a process of its own each cost more
    than their runs."""
    from swarm.cli import main
    base = tmp_path_factory.mktemp("logs")
    out = {}
    for name in EXPERIMENTS:
        said = io.StringIO()
        with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
            rc = main(["up", str(CONFIGS / f"{name}.toml"), "--in-process", "--out",
                       str(base / name)])
        assert rc == 0, said.getvalue()
        out[name] = base / name
    return out


def test_info_reports_known_counts(logs):
    run_dir = logs["exp7"]
    ticks = load_result(run_dir)["ticks"]
    r = run_swarm("log", "info", str(run_dir / "run.mcap"))
    assert r.returncode == 0, r.stderr
    text = r.stdout
    assert f"{ticks + 1:,}" in text  # clock, notes, cmds: one record a tick
    assert "leader, f1, f2, f3, f4" in text
    assert "converged" in text and f"ticks {ticks}" in text
    assert "52.55 s simulated" in text
    assert "foxglove.PoseInFrame" in text and "20.02" in text  # 20 Hz poses
    with RunLog(run_dir / "run.mcap") as log:
        counts = {c.topic.split("/", 2)[-1] if c.topic.startswith("swarm/") else c.topic:
                  c.count for c in log.channels()}
    assert counts["notes"] == counts["cmds"] == counts["clock"] == ticks + 1
    assert counts["/foxglove/pose/f3"] == ticks + 1
    assert not [c for c in counts if c.startswith(("pose/", "cmd/", "poses"))]


def test_info_at_80_columns_names_every_channel_apart(logs):
    """Every channel's name whole, the run id once (issue: all 15 bus channels were cut
    to the same ``swarm/exp7-6447-38b2…``)."""
    import os
    import subprocess
    import sys

    path = logs["exp7"] / "run.mcap"
    r = subprocess.run([sys.executable, "-m", "swarm.cli", "log", "info", str(path)],
                       capture_output=True, text=True, env={**os.environ, "COLUMNS": "80"})
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert max(len(line) for line in lines) <= 80
    with RunLog(path) as log:
        topics = [c.topic for c in log.channels()]
        run = log.metadata()["swarm"]["run"]
    listed = [line.split("│")[1].strip() for line in lines if line.count("│") > 2]
    expected = sorted(t.split("/", 2)[-1] if t.startswith("swarm/") else t for t in topics)
    assert listed == expected and len(set(listed)) == len(topics) == 20  # 6 of snapshots
    assert r.stdout.count(run) == 1


def test_foxglove_channels_validate_against_their_schemas(logs):
    path = logs["exp5"] / "run.mcap"
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        schemas = {ch.topic: summary.schemas[ch.schema_id] for ch in summary.channels.values()
                   if ch.schema_id}
        assert {s.name for s in schemas.values()} == {
            "foxglove.PoseInFrame", "foxglove.PosesInFrame", "foxglove.SceneUpdate",
            "foxglove.Log"}
        seen = defaultdict(int)
        for schema, channel, message in reader.iter_messages():
            if schema is None:
                continue
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            msg = json.loads(message.data)
            if seen[channel.topic] < 20:  # every channel, its first messages
                jsonschema.validate(msg, json.loads(schema.data))
                assert to_sdk(schema.name, msg).encode()
            seen[channel.topic] += 1
    assert seen["/foxglove/pose/leader"] > 1000 and seen["/foxglove/path"] == 1


def test_cat_filters_by_topic_and_time(logs):
    """A glob of ``pose/<robot>`` reads the per-tick log as that robot's channel."""
    r = run_swarm("log", "cat", str(logs["exp1"] / "run.mcap"), "--topic", "swarm/*/pose/f1",
                  "--start", "5", "--end", "6", "--format", "ndjson")
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in r.stdout.splitlines()]
    assert len(rows) == 21  # 5.00, 5.05, … 6.00
    assert all(row["topic"].endswith("/pose/f1") and 5 <= row["t"] <= 6 for row in rows)
    assert rows[0]["message"]["tick"] == 100
    text = run_swarm("log", "cat", str(logs["exp1"] / "run.mcap"), "--topic", "*/event/*")
    assert "event/start" in text.stdout and "event/done" in text.stdout


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_plot_draws_every_robot(name, logs, tmp_path):
    out, robots = plot_run(logs[name] / "run.mcap", tmp_path / f"{name}.png")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 50_000
    expected = ["leader"] + [r["id"] for r in load_result(logs[name])["robots"]
                             if r["role"] == "follower"]
    assert robots == expected


def test_plot_marks_each_robots_settling_time(logs):
    from swarm.logs.plot import load_series

    with RunLog(logs["exp4"] / "run.mcap") as log:
        _cfg, series = load_series(log)
    result = load_result(logs["exp4"])
    assert series.settling_s == {r["id"]: r["settling_time_s"] for r in result["robots"]}
    assert all(v is not None and 0 < v < result["sim_time_s"]
               for v in series.settling_s.values())


def test_bad_log_file_is_one_line(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_text("hello")
    r = run_swarm("log", "info", str(bad))
    assert r.returncode == 2 and r.stderr.strip() == f"swarm: error: {bad}: not an MCAP file"


def test_killed_recorder_loses_at_most_the_last_chunk_and_recover_repairs(tmp_path):
    # exp7 with NEAR_GOAL: converged at t = 19.45 s; the log has 600 kB near t = 10 s
    run_dir = tmp_path / "run"
    proc = start_swarm("up", str(config_variant(tmp_path, "exp7", NEAR_GOAL)), "--rate", "4",
                       "--out", str(run_dir))
    try:
        deadline = time.monotonic() + liveness_s(60)
        while not (run_dir / "run.mcap").exists() or \
                (run_dir / "run.mcap").stat().st_size < 140_000:  # about 10 s of the run
            assert time.monotonic() < deadline
            time.sleep(0.05)
        pids = json.loads((run_dir / "pids.json").read_text())
        os.kill(pids["recorder"], signal.SIGKILL)
        out, err = proc.communicate(timeout=liveness_s(120))
    finally:
        kill_if_running(proc)
    assert proc.returncode == 0, out + err  # the run goes on without its recorder
    assert "run.mcap is incomplete: the recorder exited (-9)" in " ".join(out.split()), out
    result = load_result(run_dir)
    assert result["mcap_complete"] is False
    exit_event = [e for e in result["events"] if e["kind"] == "process_exit"]
    assert [(e["process"], e["exit_code"]) for e in exit_event] == [("recorder", -9)]
    killed_at = exit_event[0]["t"]  # the launcher's clock when it noticed

    truncated = run_dir / "run.mcap"
    assert not scan(truncated, keep_messages=False).complete
    r = run_swarm("log", "recover", str(truncated), "-o", str(tmp_path / "fixed.mcap"))
    assert r.returncode == 0, r.stderr
    assert "was truncated" in r.stdout
    with open(tmp_path / "fixed.mcap", "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and summary.statistics.message_count > 1000
    by_topic = defaultdict(list)
    for m in iter_messages(tmp_path / "fixed.mcap"):
        by_topic[m.topic].append(m)
    for topic, msgs in by_topic.items():  # nothing missing in the middle
        assert [m.sequence for m in msgs] == list(range(len(msgs))), topic
    clock = next(t for t in by_topic if t.endswith("/clock"))
    last_t = by_topic[clock][-1].log_time_ns / 1e9
    lost_s = killed_at - last_t
    # at most the chunk being filled: FLUSH_EVERY_S of simulated time, plus the
    # launcher's own delay in noticing (0.1 s wall = 0.4 s simulated at --rate 4)
    assert -0.5 <= lost_s <= FLUSH_EVERY_S + 0.5, lost_s
    print(f"recorder killed at t = {killed_at:.2f} s; recovered up to {last_t:.2f} s")


def test_export_csv_has_a_row_per_robot_per_tick_and_the_final_errors(logs, tmp_path):
    import csv

    run_dir = logs["exp3"]
    result = load_result(run_dir)
    out = tmp_path / "exp3.csv"
    r = run_swarm("log", "export", str(run_dir / "run.mcap"), "--format", "csv", "-o", str(out))
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(out.read_text().splitlines()))
    robots = [x["id"] for x in result["robots"]]
    assert len(rows) == (result["ticks"] + 1) * len(robots)
    last = {row["robot"]: row for row in rows if int(row["tick"]) == result["ticks"]}
    for robot in result["robots"]:
        row = last[robot["id"]]
        assert [float(row[k]) for k in ("x", "y", "theta")] == robot["final_pose"]
        assert float(row["distance_error_m"]) == robot["distance_error_m"]
        assert float(row["angle_error_rad"]) == robot["angle_error_rad"]
    first = [row for row in rows if row["tick"] == "0"]
    assert all(row["v"] != "" for row in first)  # every controller answered tick 0


def test_export_parquet_is_the_csvs_table_typed(logs, tmp_path):
    import csv

    import pandas as pd

    log = logs["exp3"] / "run.mcap"
    out, out_csv = tmp_path / "exp3.parquet", tmp_path / "exp3.csv"
    r = run_swarm("log", "export", str(log), "--format", "parquet", "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert run_swarm("log", "export", str(log), "-o", str(out_csv)).returncode == 0
    frame = pd.read_parquet(out)
    rows = list(csv.DictReader(out_csv.read_text().splitlines()))
    result = load_result(logs["exp3"])
    assert len(frame) == len(rows) == (result["ticks"] + 1) * len(result["robots"])
    assert str(frame["robot"].dtype) == "category" and str(frame["tick"].dtype) == "int64"
    for name in frame.columns:  # every value as the CSV writes it (repr reads back exactly)
        column = frame[name].tolist()
        assert [str(v) for v in column] == [row[name] for row in rows], name


def test_export_ros2_is_a_bag_of_the_run(logs, tmp_path):
    from rosbags.highlevel import AnyReader

    run_dir = logs["exp3"]
    result = load_result(run_dir)
    bag = tmp_path / "exp3_bag"
    r = run_swarm("log", "export", str(run_dir / "run.mcap"), "--format", "ros2", "-o",
                  str(bag))
    assert r.returncode == 0, r.stderr
    robots = [x["id"] for x in result["robots"]]
    with AnyReader([bag]) as reader:
        counts = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        last = {}
        for conn, _t, raw in reader.messages([c for c in reader.connections
                                              if c.topic.endswith("/pose")]):
            last[conn.topic] = reader.deserialize(raw, conn.msgtype)
    ticks = result["ticks"] + 1
    assert counts["/tf"] == ("tf2_msgs/msg/TFMessage", ticks)
    assert counts["/leader/plan"] == ("nav_msgs/msg/Path", 1)
    assert counts["/obstacles"] == ("visualization_msgs/msg/MarkerArray", 1)
    for robot in result["robots"]:
        assert counts[f"/{robot['id']}/pose"] == ("geometry_msgs/msg/PoseStamped", ticks)
        assert counts[f"/{robot['id']}/cmd_vel"] == ("geometry_msgs/msg/Twist", ticks)
        pose = last[f"/{robot['id']}/pose"].pose
        assert [pose.position.x, pose.position.y] == robot["final_pose"][:2]
    assert len(counts) == 3 + 2 * len(robots)
    again = run_swarm("log", "export", str(run_dir / "run.mcap"), "--format", "ros2", "-o",
                      str(bag))
    assert again.returncode == 2 and again.stderr.strip() == \
        f"swarm: error: -o: {bag} exists; --force replaces it"


def _damaged_copies(src, folder):
    """Four broken logs: the magic alone, the first 100 bytes, 200 bytes garbled in
    the middle, and 50 garbled in the middle of the first chunk (its compressed
    records: zstd or the chunk's CRC finds it)."""
    data = bytearray(src.read_bytes())
    (folder / "magic.mcap").write_bytes(data[:8])
    (folder / "head.mcap").write_bytes(data[:100])
    with open(src, "rb") as fh:
        first = min(make_reader(fh).get_summary().chunk_indexes,
                    key=lambda c: c.chunk_start_offset)
    at = first.chunk_start_offset + first.chunk_length // 2
    chunk = bytearray(data)
    chunk[at:at + 50] = bytes(b ^ 0xFF for b in chunk[at:at + 50])
    (folder / "chunk.mcap").write_bytes(chunk)
    mid = len(data) // 2
    data[mid:mid + 200] = bytes(b ^ 0xFF for b in data[mid:mid + 200])
    (folder / "garbled.mcap").write_bytes(data)
    return ["magic.mcap", "head.mcap", "garbled.mcap", "chunk.mcap"]


@pytest.mark.parametrize("command", [["info"], ["cat"], ["plot", "-o", "{tmp}/p.png"],
                                     ["export", "-o", "{tmp}/e.csv"]])
def test_a_damaged_log_is_one_line_naming_it(logs, tmp_path, capsys, command):
    from swarm.cli import main
    for name in _damaged_copies(logs["exp3"] / "run.mcap", tmp_path):
        argv = ["log", command[0], str(tmp_path / name),
                *(a.format(tmp=tmp_path) for a in command[1:])]
        rc = main(argv)
        err = capsys.readouterr().err.strip()
        if rc == 0 and name != "chunk.mcap":  # what the readable part holds (info of a
            continue  # head, a summary intact); a garbled chunk is read by all but info
        if rc == 0 and command == ["info"]:  # info reads the summary alone
            continue
        assert rc == 2, (argv, err)
        assert err.splitlines()[-1].startswith(f"swarm: error: {tmp_path / name}: "), err
        assert len(err.splitlines()) == 1, err
    assert main(["log", "info", str(tmp_path / "magic.mcap")]) == 2  # never a silent pass


@pytest.mark.parametrize(("argv", "expected"), [
    (["log", "export", "{log}", "-o", "{log}"], "-o: {log} is the log itself"),
    (["log", "plot", "{log}", "-o", "{tmp}/adir"], "-o: {tmp}/adir is a folder"),
    (["log", "recover", "{log}", "-o", "{tmp}/adir"], "{tmp}/adir: is a folder, not a file"),
    (["log", "recover", "{log}", "-o", "{tmp}/afile/x.mcap"], "{tmp}/afile: is a file"),
    (["log", "cat", "{log}", "--start", "10", "--end", "5"], "--end: 5.0 is before --start"),
    (["log", "cat", "{log}", "--start", "nan"], "--start: must be a time >= 0 s"),
    (["log", "info", "{tmp}/adir"], "{tmp}/adir: is a folder, not a log file"),
    (["scenario", "grid", "--followers", "4", "-o", "{tmp}/adir"], "{tmp}/adir: is a folder"),
    (["scenario", "grid", "--followers", "4", "-o", "{tmp}/afile/x.toml"],
     "{tmp}/afile: is a file"),
])
def test_an_output_or_range_that_cannot_be_is_one_line_and_nothing_changes(
        logs, tmp_path, capsys, argv, expected):
    from swarm.cli import main
    log = tmp_path / "run.mcap"
    log.write_bytes((logs["exp3"] / "run.mcap").read_bytes())
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("mine")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    rc = main([a.format(log=log, tmp=tmp_path) for a in argv])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert err.startswith("swarm: error: " + expected.format(log=log, tmp=tmp_path)), err
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()} == before
    assert list((tmp_path / "adir").iterdir()) == []


def test_plot_without_a_suffix_says_the_file_it_wrote(logs, tmp_path, capsys):
    from swarm.cli import main
    assert main(["log", "plot", str(logs["exp3"] / "run.mcap"), "-o", str(tmp_path / "fig")]) == 0
    assert f"wrote {tmp_path / 'fig.png'} " in capsys.readouterr().out
    assert (tmp_path / "fig.png").is_file()


def test_the_integrations_pages_examples_run(tmp_path):
    """docs/integrations.md: its shell and Python blocks, in order, in one folder (the
    doc-example tests of every page will take this over: their convention, an
    ``integration`` marker in the info string, is the one used here)."""
    import re
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    text = (root / "docs" / "integrations.md").read_text(encoding="utf-8")
    blocks = re.findall(r"^```(\w+)([^\n]*)\n(.*?)^```$", text, flags=re.S | re.M)
    shutil.copytree(root / "configs", tmp_path / "configs")
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}"}
    ran = 0
    for language, marker, body in blocks:
        if marker.strip() == "illustrative":
            continue
        assert language in ("sh", "python") and marker.strip() == "integration", language
        argv = ["bash", "-e", "-o", "pipefail", "-c", body] if language == "sh" else \
            [sys.executable, "-c", body]
        done = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True,
                              timeout=liveness_s(120))
        assert done.returncode == 0, body + done.stdout + done.stderr
        ran += 1
    assert ran == 6  # the RL environment's block too
