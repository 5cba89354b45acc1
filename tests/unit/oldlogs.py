"""Logs written by an earlier release, and what every log tool answered on them then.

``tests/fixtures/logs/`` holds four small run logs. Three were written by swarm at
`5bf577c` (the release before the log was laid out per tick at every size and its
chunks compressed): ``exp1-per-robot.mcap`` (``swarm up configs/exp1.toml --in-process
--set sim.max_time_s=3``), and the run of ``exp7-join-faults.toml`` (a joiner, a
lossy network) logged per robot (``exp7-per-robot.mcap``) and per tick
(``exp7-per-tick.mcap``, ``--set log.per_robot_max=0``), uncompressed. The fourth,
``exp7-layout2.mcap``, is the same run written at `8390fc8` (log layout 2, the release
before layout 3's byte planes). ``answers.json`` is what :func:`answers` gave on each
with the code that wrote it; ``tests/unit/test_old_logs.py`` holds today's tools to
it, so a log written before still opens and reads the same. Do not record them
again: they pin the past (``python -m tests.unit.oldlogs NAME...`` wrote each once,
on its commit).

Every answer is a plain JSON value, bulky ones as a SHA-256 of their canonical
JSON, so that only what a tool gives is compared, never how.
"""

from __future__ import annotations

import asyncio
import dataclasses
import hashlib
import io
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
LOGS = ROOT / "tests" / "fixtures" / "logs"
#: The fixtures, each with the commit whose code wrote it and its answers.
FIXTURES = ("exp1-per-robot", "exp7-per-robot", "exp7-per-tick", "exp7-layout2")
ANSWERS = LOGS / "answers.json"


def digest(value: Any) -> str:
    """SHA-256 of ``value``'s canonical JSON (bytes as hex; NaN as JSON's NaN)."""
    text = json.dumps(value, sort_keys=True, separators=(",", ":"),
                      default=lambda v: v.hex() if isinstance(v, bytes) else repr(v))
    return hashlib.sha256(text.encode()).hexdigest()


def reader_answers(path: Path) -> dict[str, Any]:
    """``swarm.logs.reader``: the summary, the channels, metadata, config, messages."""
    from swarm.logs.reader import RunLog, iter_messages

    with RunLog(path) as log:
        cfg = log.config()
        assert cfg is not None
        channels = sorted((c.topic, c.encoding, c.schema, c.count) for c in log.channels())
        messages = [(m.topic, m.log_time_ns, m.sequence, m.data.hex(), m.encoding)
                    for m in log.messages()]
        last_done = log.last("event/done")
        clock = log.topic("clock")
        mid = (log.time_range_ns()[0] + log.time_range_ns()[1]) // 2
        at = log.at(clock, mid) if clock else None
        return {"indexed": log.indexed, "count": log.message_count(),
                "range_ns": list(log.time_range_ns()), "channels": channels,
                "metadata": log.metadata(), "config_name": cfg.name,
                "slots": {r: list(s) for r, s in log.slots(cfg).items()},
                "references": log.references(cfg),
                "messages": digest(messages), "messages_n": len(messages),
                "done": None if last_done is None else last_done.msg,
                "clock_at_mid": None if at is None else [at.t, at.msg],
                "file_order": digest([(m.topic, m.log_time_ns, m.sequence, m.data.hex())
                                      for m in iter_messages(path)])}


def info_answers(path: Path) -> dict[str, Any]:
    """``swarm log info``: what it found, and its rendering (path left out)."""
    from rich.console import Console

    from swarm.logs.info import log_info, render_info

    info = log_info(path)
    console = Console(file=io.StringIO(), width=120, color_system=None)
    # the path given as FILE before rendering: the table's width follows its longest
    # row, so a path replaced afterwards left the checkout's path length in the padding
    console.print(render_info(dataclasses.replace(info, path=Path("FILE"))))
    text = console.file.getvalue()  # type: ignore[attr-defined]
    return {"indexed": info.indexed, "size_bytes": info.size_bytes,
            "duration_s": info.duration_s, "start_s": info.start_s, "end_s": info.end_s,
            "messages": info.messages, "channels": [list(c) for c in info.channels],
            "metadata": info.metadata, "robots": info.robots, "outcome": info.outcome,
            "rendered": digest(text)}


def cat_answers(path: Path) -> dict[str, Any]:
    """``swarm log cat`` as text and NDJSON, of everything and of a few topic globs."""
    from swarm.logs.cat import cat

    out: dict[str, Any] = {}
    for name, topic, start, end, fmt in (
            ("all_text", None, None, None, "text"), ("all_ndjson", None, None, None, "ndjson"),
            ("pose_f1", "swarm/*/pose/f1", 1.0, 2.0, "ndjson"),
            ("cmd_f1", "*/cmd/f1", None, None, "ndjson"),
            ("clock", "*/clock", 2.0, None, "text"), ("foxglove", "/foxglove/*", None, None,
                                                       "ndjson")):
        buf = io.StringIO()
        assert cat(path, topic, start, end, fmt, buf) == 0
        lines = buf.getvalue().splitlines()
        out[name] = {"lines": len(lines), "sha256": digest(lines)}
    return out


def plot_answers(path: Path) -> dict[str, Any]:
    """``swarm log plot``: the series it draws, and the robots of the figure."""
    from swarm.logs.plot import load_series, plot_run
    from swarm.logs.reader import RunLog

    with RunLog(path) as log:
        _cfg, series = load_series(log)
    with tempfile.TemporaryDirectory() as tmp:
        _out, drawn = plot_run(path, Path(tmp) / "fig.png")
    return {"name": series.name, "poses": digest(series.poses), "errors": digest(series.errors),
            "path": series.path, "settling_s": series.settling_s, "drawn": drawn}


def export_answers(path: Path) -> dict[str, Any]:
    """``swarm log export``: the CSV's text, the Parquet file read back, the bag's messages."""
    import pyarrow.parquet as pq
    from rosbags.highlevel import AnyReader

    from swarm.logs.export import export
    from swarm.logs.export.csv import csv_text
    from swarm.logs.export.table import run_table

    table = run_table(path)
    out: dict[str, Any] = {"rows": table.rows, "robots": list(table.robots),
                           "csv": digest(csv_text(table))}
    with tempfile.TemporaryDirectory() as tmp:
        csv_out, rows, _what = export(path, "csv", Path(tmp) / "run.csv")
        out["csv_file"] = [rows, digest(csv_out.read_text())]
        pq_out, rows, _what = export(path, "parquet", Path(tmp) / "run.parquet")
        arrow = pq.read_table(pq_out)
        meta = {k.decode(): v.decode() for k, v in (arrow.schema.metadata or {}).items()}
        out["parquet"] = [rows, digest(arrow.to_pydict()), digest(meta),
                          [str(f.type) for f in arrow.schema]]
        bag, count, _what = export(path, "ros2", Path(tmp) / "bag")
        with AnyReader([bag]) as reader:
            bag_messages = [(c.topic, c.msgtype, t, raw.hex())
                            for c, t, raw in reader.messages()]
        out["ros2"] = [count, digest(sorted(bag_messages))]
    return out


def tui_answers(path: Path) -> dict[str, Any]:
    """``swarm log view``, headless: what it loads and shows at a few cursor positions."""
    from swarm.logs.tui import LogViewer

    async def run() -> dict[str, Any]:
        app = LogViewer(path)
        async with app.run_test(size=(130, 42)) as pilot:
            for _ in range(400):
                if app.curves:
                    break
                await pilot.pause(0.05)
            table = app.query_one("#channels")
            rows = [[str(c) for c in table.get_row_at(i)]  # type: ignore[attr-defined]
                    for i in range(table.row_count)]  # type: ignore[attr-defined]
            shown = {}
            for where in ("home", "right", "right", "shift+right", "end"):
                await pilot.press(where)
                await pilot.pause(0.05)
                shown[where + str(app.cursor_ns)] = [
                    app.poses_at(app.cursor_ns), str(app.query_one("#map").render())]
            await pilot.press("down", "down", "down")
            await pilot.pause(0.05)
            inspector = [app.topic, str(app.query_one("#inspector").render())]
            answer = {"range_ns": [app.start_ns, app.end_ns], "sub_title": app.sub_title,
                      "clock_topic": app.clock_topic, "channels": rows,
                      "curves": digest(app.curves), "curve_robots": sorted(app.curves),
                      "shown": digest(shown), "inspector": digest(inspector)}
            await pilot.press("q")
        return answer

    return asyncio.run(run())


class _Capture:
    """What ``swarm log serve``'s player hands its server, kept (the server's two calls)."""

    def __init__(self) -> None:
        self.sent: list[Any] = []

    def log_recorded(self, log_time_ns: int, topic: str, schema: str, schema_data: bytes,
                     encoding: str, data: bytes) -> None:
        self.sent.append([log_time_ns, topic, schema, schema_data.hex(), encoding, data.hex()])

    def log(self, log_time_ns: int, messages: Any) -> None:
        self.sent.extend([log_time_ns, t, s, b.hex()] for t, s, b in messages)


def serve_sent(path: Path) -> tuple[Any, list[Any]]:
    """``swarm log serve``'s player on ``path`` played through to the end at a speed
    that leaves no wait: (the player, closed; every message it sent, in order)."""
    from swarm.logs.serve import Player

    player = Player(path, rate=1e12)
    try:
        capture = _Capture()
        player.play()
        for _ in range(1_000_000):
            wait, state = player.step(capture)  # type: ignore[arg-type]
            if state is not None:
                break
            assert wait < 0.1
        return player, capture.sent
    finally:
        player.close()


def serve_answers(path: Path) -> dict[str, Any]:
    """``swarm log serve``'s player: the channels it plays and every message it sends."""
    player, sent = serve_sent(path)
    return {"range_ns": list(player.range_ns), "topics": player.topics,
            "errors_robots": None if player.mirror is None else sorted(player.mirror.slots),
            "sent": digest(sent), "sent_n": len(sent)}


def compare_answers(path: Path) -> dict[str, Any]:
    """The log comparison of the tests: every lockstep stream."""
    from swarm.logs.compare import lockstep_streams

    streams = lockstep_streams(path)
    return {leaf: [len(v), digest([d.hex() for d in v])] for leaf, v in sorted(streams.items())}


TOOLS = {"reader": reader_answers, "info": info_answers, "cat": cat_answers,
         "plot": plot_answers, "export": export_answers, "tui": tui_answers,
         "serve": serve_answers, "compare": compare_answers}


def answers(path: Path) -> dict[str, Any]:
    """Every tool's answers on the log at ``path``."""
    return {name: tool(path) for name, tool in TOOLS.items()}


def record(names: list[str]) -> None:
    """Record the answers of the fixtures ``names`` (those of every other stay)."""
    data = json.loads(ANSWERS.read_text()) if ANSWERS.exists() else {}
    data.update({name: answers(LOGS / f"{name}.mcap") for name in names})
    ANSWERS.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    record(sys.argv[1:])
    sys.stdout.write(f"wrote {ANSWERS}\n")
