"""``swarm log verify``: a whole log passes (of layout 2, and of layout 1 per robot and
per tick); a log with one message missing or logged twice fails naming it; a log
that cannot be checked is one line, exit 2."""

from __future__ import annotations

import pytest

from swarm.cli import main
from swarm.config import parse_config
from swarm.logs.verify import verify
from swarm.logs.writer import Recording, RunLogWriter, write_run_metadata
from tests.unit.runlogs import LAYOUTS, exp7_doc, write_log

DT = 0.05


def doc(**extra):
    d = exp7_doc(4.0, latency_s=0.1, dropout=0.2)  # faults: a lossy run logs alike
    d["log"] = {**d.get("log", {}), "snapshot_every_s": 1.0, **extra}
    return d


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    return write_log(tmp_path_factory.mktemp("v") / "run.mcap", doc())


def at(tick: int) -> float:
    return tick * DT


@pytest.mark.parametrize("layout", LAYOUTS)
def test_a_whole_log_passes(layout, tmp_path, capsys):
    path = write_log(tmp_path / "run.mcap", doc(), layout=layout)
    assert main(["log", "verify", str(path)]) == 0
    out = capsys.readouterr().out
    assert "complete: ticks 0-80, 6 robots" in out, out


@pytest.mark.parametrize(("layout", "leaf", "tick", "named"), [
    ("layout3", "clock", 31, "clock of tick 31: missing"),
    ("layout3", "notes", 12, "notes of tick 12: missing"),
    ("layout3", "cmds", 33, "cmd/leader of tick 33: missing"),
    ("layout3", "cmds", 80, "cmd/leader of tick 80: missing"),  # the last clock's answers
    ("layout3", "event/join", 20, "event/join: 1 missing (0 in the log, world put 1)"),
    ("layout3", "state/world", 40, "state/world of tick 40: missing"),
    ("layout3", "state/f3", 60, "state/f3 of tick 60: missing"),
    ("per_robot", "clock", 31, "clock of tick 31: missing"),
    ("per_robot", "pose/f2", 12, "pose/f2 of tick 12: missing"),
    ("per_robot", "cmd/f2", 33, "cmd/f2 of tick 33: missing"),
    ("per_robot", "cmd/late", 80, "cmd/late of tick 80: missing"),  # the last clock's answer
    ("per_robot", "state/f3", 60, "state/f3 of tick 60: missing"),
    ("per_tick", "poses", 12, "pose/leader of tick 12: missing"),
    ("per_tick", "cmds", 33, "cmd/leader of tick 33: missing"),
])
def test_a_missing_message_is_named(layout, leaf, tick, named, tmp_path, capsys):
    path = write_log(tmp_path / "run.mcap", doc(), layout=layout,
                     drop=lambda k, t: k == leaf and abs(t - at(tick)) < 1e-9)
    assert main(["log", "verify", str(path)]) == 1
    assert capsys.readouterr().out.strip() == f"{path}: {named}"


def twice_log(path, leaf, tick):
    """The log of ``doc()`` with ``leaf``'s message of ``tick`` logged twice."""
    from swarm.config import config_toml, to_scenario
    from swarm.runner.inprocess import run_in_process

    cfg = parse_config(doc(), "test")
    text = config_toml(cfg)
    writer = RunLogWriter(path)
    write_run_metadata(writer, "test-1-abcdef", "test.toml", 0, text)
    recording = Recording(writer, text)

    def sink(k, t, data):
        for _ in range(2 if k == leaf and abs(t - at(tick)) < 1e-9 else 1):
            recording.record("swarm/test-1-abcdef/" + k, data, t)

    run_in_process(to_scenario(cfg), 0, keep_trajectory=False, sink=sink)
    writer.finish()
    return path


@pytest.mark.parametrize(("leaf", "tick", "named"), [
    ("clock", 7, "clock of tick 7: logged 2 times"),
    ("notes", 8, "notes of tick 8: logged 2 times"),
    ("cmds", 9, "cmd/f1 of tick 9: logged 2 times"),
    ("event/start", 0, "event/start: 1 more in the log than world put (2 against 1)"),
])
def test_a_message_logged_twice_is_named(leaf, tick, named, tmp_path):
    path = twice_log(tmp_path / "run.mcap", leaf, tick)
    assert verify(path).missing == named


def test_a_log_without_done_is_missing_its_end(tmp_path):
    path = write_log(tmp_path / "run.mcap", doc(), drop=lambda k, _t: k == "event/done")
    assert verify(path).missing.startswith("event/done: not in the log (it stops at tick 80")


def test_a_log_that_cannot_be_checked_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not a log")
    assert main(["log", "verify", str(bad)]) == 2
    assert capsys.readouterr().err.strip() == f"swarm: error: {bad}: not an MCAP file"
