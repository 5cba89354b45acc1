"""Logs written by the releases before layout 2 and before layout 3 still open, and every
tool reads them as it did (tests/unit/oldlogs.py: the fixtures and what those releases
answered); a log of layout 3 of the same run reads the same through every tool."""

from __future__ import annotations

import copy
import io
import json
import re
import tomllib

import msgpack
import pytest
from mcap.reader import make_reader

from swarm.logs.cat import cat
from swarm.logs.reader import RunLog
from tests.unit.oldlogs import ANSWERS, FIXTURES, LOGS, TOOLS, digest, serve_sent
from tests.unit.runlogs import write_log

PINNED = json.loads(ANSWERS.read_text())
#: What changed on purpose: ``cat`` of a glob naming ``pose/`` or ``cmd/`` shows a log
#: laid out per tick as per-robot channels (test below); before, it showed nothing.
CHANGED = {("exp7-per-tick", "cat"): ("pose_f1", "cmd_f1")}


def as_json(value):
    return json.loads(json.dumps(value, sort_keys=True, default=lambda v: v.hex()))


@pytest.mark.parametrize("tool", list(TOOLS))
@pytest.mark.parametrize("name", FIXTURES)
def test_every_tool_answers_as_the_release_that_wrote_the_log(name, tool):
    got, want = as_json(TOOLS[tool](LOGS / f"{name}.mcap")), dict(PINNED[name][tool])
    for key in CHANGED.get((name, tool), ()):
        assert got.pop(key) != want.pop(key)
    assert got == want


def cat_lines(path, pattern, start=None, end=None, fmt="ndjson"):
    """``swarm log cat``'s lines, the run's id in every topic made ``RUN``."""
    buf = io.StringIO()
    assert cat(path, pattern, start, end, fmt, buf) == 0
    return [re.sub(r"swarm/[^/\s]+/", "swarm/RUN/", line) for line in buf.getvalue().splitlines()]


@pytest.mark.parametrize(("pattern", "start", "end"), [
    ("swarm/*/pose/f1", 1.0, 2.0), ("swarm/*/pose/*", None, None), ("*/cmd/*", None, None),
    ("swarm/*/pose/late", 0.9, 1.3), ("swarm/*/cmd/f3", 0.5, 1.2)])
def test_cat_shows_a_log_laid_out_per_tick_as_the_per_robot_log_of_the_same_run(
        pattern, start, end):
    per_robot = cat_lines(LOGS / "exp7-per-robot.mcap", pattern, start, end)
    assert per_robot  # the glob names something
    assert cat_lines(LOGS / "exp7-per-tick.mcap", pattern, start, end) == per_robot


@pytest.fixture(scope="module")
def new_log(tmp_path_factory):
    """The run of the exp7 fixtures, logged by this swarm (layout 3)."""
    doc = tomllib.loads((LOGS / "exp7-join-faults.toml").read_text())
    return write_log(tmp_path_factory.mktemp("layout3") / "run.mcap", doc)


def test_a_log_of_layout_3_is_three_records_a_tick_as_planes_and_compressed(new_log):
    with RunLog(new_log) as log:
        assert log.metadata()["swarm"]["log_layout"] == "3"
        counts = {c.topic.split("/", 2)[-1]: c.count for c in log.channels()
                  if c.topic.startswith("swarm/")}
        ticks = counts["clock"]
        assert counts["notes"] == counts["cmds"] == ticks == 61
        assert not [c for c in counts if c.startswith(("pose/", "cmd/", "poses"))]
        chunks = log.summary.chunk_indexes if log.summary else []
        assert chunks and {c.compression for c in chunks} == {"zstd"}
    assert new_log.stat().st_size < (LOGS / "exp7-per-robot.mcap").stat().st_size / 3
    with open(new_log, "rb") as fh:  # as the file holds them, not as the reader gives them
        held = {ch.topic.rsplit("/", 1)[-1]: set(msgpack.unpackb(m.data))
                for _s, ch, m in make_reader(fh).iter_messages() if ch.topic.startswith("swarm/")}
    assert "xyt_planes" in held["clock"] and "xyt" not in held["clock"]
    assert "cmd_planes" in held["cmds"] and "cmds" not in held["cmds"]


def test_a_log_of_layout_3_reads_as_the_log_of_layout_2_of_the_same_run(new_log,
                                                                          new_answers):
    """The fixture of layout 2 was written by the release before layout 3 (8390fc8):
    the same messages byte for byte, and every tool's answers the same."""
    from swarm.logs.compare import first_difference

    layout2 = LOGS / "exp7-layout2.mcap"
    assert first_difference(new_log, layout2) is None
    got, sent = new_answers
    for tool, answer in SAME_RUN:
        assert got[tool][answer] == PINNED["exp7-layout2"][tool][answer], (tool, answer)
    assert sent == serve_sent(layout2)[1]


#: What every tool gives on the same run whatever the layout: (tool, answer) pairs
#: that hold no channel list, count of messages, run id or metadata.
SAME_RUN = [("plot", "poses"), ("plot", "errors"), ("plot", "path"), ("plot", "drawn"),
            ("export", "csv"), ("export", "rows"), ("export", "robots"),
            ("tui", "curves"), ("tui", "range_ns"), ("tui", "shown"),
            ("serve", "sent_n"), ("serve", "range_ns"), ("serve", "errors_robots"),
            ("reader", "done"), ("reader", "clock_at_mid"), ("reader", "slots"),
            ("info", "robots"), ("info", "outcome"), ("info", "duration_s")]


@pytest.fixture(scope="module")
def new_answers(new_log):
    """The tools' answers of :data:`SAME_RUN` on the log of layout 3, and what ``swarm
    log serve`` sends of it (both comparisons below read them)."""
    return ({tool: as_json(TOOLS[tool](new_log)) for tool in {t for t, _ in SAME_RUN}},
            serve_sent(new_log)[1])


def test_a_log_of_layout_3_reads_as_the_per_robot_log_of_the_same_run(new_log, new_answers):
    got, sent = copy.deepcopy(new_answers[0]), new_answers[1]
    old = PINNED["exp7-per-robot"]
    got["reader"]["done"].pop("counts")  # done's counts came after those logs (issue 32)
    for tool, answer in SAME_RUN:
        assert got[tool][answer] == old[tool][answer], (tool, answer)
    assert got["export"]["parquet"][1] == old["export"]["parquet"][1]  # the table itself
    # the same Foxglove messages at the same times (a clock's before or after the poses
    # derived from it: the order within a tick is not the log's contract)
    # (but done's line, which gained its counts)
    assert but_done(sent) == but_done(serve_sent(LOGS / "exp7-per-robot.mcap")[1])
    for pattern in ("swarm/*/pose/*", "*/cmd/*", "*/pose/f1", "/foxglove/*"):
        assert [x for x in cat_lines(new_log, pattern) if '"message":"done ' not in x] == \
            [x for x in cat_lines(LOGS / "exp7-per-robot.mcap", pattern)
             if '"message":"done ' not in x]


def but_done(sent):
    """The served messages sorted, but the Foxglove log line of ``done``."""
    return sorted(m for m in sent if not (m[1] == "/foxglove/log" and
                                          b'"message":"done ' in bytes.fromhex(m[-1])))


@pytest.mark.parametrize("layout", ["per_robot", "per_tick"])
def test_layout_1_as_the_tests_write_it_is_what_that_release_wrote(tmp_path, layout):
    """tests/unit/layout1.py, which the log tools' tests write old logs with, against the
    logs that release wrote: every lockstep message the same, byte for byte."""
    from swarm.logs.compare import first_difference

    doc = tomllib.loads((LOGS / "exp7-join-faults.toml").read_text())
    if layout == "per_tick":
        doc["log"] = {"per_robot_max": 0}
    ours = write_log(tmp_path / "run.mcap", doc, layout=layout)
    assert first_difference(ours, LOGS / f"exp7-{layout.replace('_', '-')}.mcap") is None


def test_the_answers_are_pinned_for_every_fixture_and_tool():
    assert sorted(PINNED) == sorted(FIXTURES)
    assert all(sorted(PINNED[name]) == sorted(TOOLS) for name in FIXTURES)
    assert len({PINNED[name]["reader"]["messages"] for name in FIXTURES}) == len(FIXTURES)
    assert digest([]) == digest([])  # canonical: the same value, the same digest


def test_swarm_log_serve_stops_at_a_garbled_chunk_rather_than_play_it(new_log, tmp_path):
    from mcap.stream_reader import CRCValidationError
    from zstandard import ZstdError

    data = bytearray(new_log.read_bytes())
    with open(new_log, "rb") as fh:
        chunks = sorted(make_reader(fh).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    at = chunks[0].chunk_start_offset + chunks[0].chunk_length // 2
    data[at:at + 50] = bytes(b ^ 0xFF for b in data[at:at + 50])
    garbled = tmp_path / "garbled.mcap"
    garbled.write_bytes(data)
    with pytest.raises((CRCValidationError, ZstdError)):
        serve_sent(garbled)
