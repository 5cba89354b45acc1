"""The run log written from known-valid messages (their time given) equals the log
written by decoding each one: the same records, Foxglove channels included."""

from __future__ import annotations

import dataclasses
import tomllib

import pytest
import tomli_w
from mcap.reader import make_reader

from swarm.config import parse_config, to_scenario
from swarm.logs.writer import Recording, RunLogWriter
from swarm.runner.inprocess import run_in_process
from swarm.runner.scenarios import grid_scenario
from tests.conftest import CONFIGS


def records(path):
    with open(path, "rb") as fh:
        return [(ch.topic, m.log_time, m.sequence, m.data)
                for _s, ch, m in make_reader(fh).iter_messages(log_time_order=False)]


@pytest.mark.parametrize("which", ["exp7", "grid70"])
def test_a_log_written_with_known_times_is_the_log_written_by_decoding(tmp_path, which):
    doc = grid_scenario(70) if which == "grid70" else \
        tomllib.loads((CONFIGS / "exp7.toml").read_text())
    sc = dataclasses.replace(to_scenario(parse_config(doc)), max_time_s=1.0)
    text = tomli_w.dumps(doc)
    logs = {}
    for known in (False, True):
        path = tmp_path / f"{known}.mcap"
        writer = RunLogWriter(path)
        recording = Recording(writer, text)
        run_in_process(sc, 0, keep_trajectory=False,
                       sink=lambda leaf, t, data, r=recording, k=known:
                       r.record("swarm/x/" + leaf, data, t if k else None))
        writer.finish()
        logs[known] = records(path)
    assert logs[True] == logs[False]
    topics = [topic for topic, *_ in logs[True]]
    per_robot = which == "exp7"  # ≤ 64 robots: Foxglove channels per robot; 71: not
    assert {"swarm/x/clock", "swarm/x/notes", "swarm/x/cmds"} <= set(topics)
    assert not [t for t in topics if t.startswith(("swarm/x/pose", "swarm/x/cmd/"))]
    assert ("/foxglove/pose/f1" in topics) == per_robot
    assert topics.count("swarm/x/clock") == topics.count("swarm/x/notes") == 21
    assert topics.count("/foxglove/scene") == (3 if per_robot else 2)  # every 10th, 20th tick


def test_every_tick_is_one_clock_one_notes_and_one_cmds_record_of_every_robot(tmp_path):
    """71 robots: three records a tick hold what 142 per-robot ones did: the clock every
    robot's pose, ``notes`` its note, ``cmds`` its command, in the clock's order."""
    from swarm.bus import codec

    doc = grid_scenario(70)
    sc = dataclasses.replace(to_scenario(parse_config(doc)), max_time_s=1.0)
    out: dict[str, list[bytes]] = {}
    run_in_process(sc, 0, keep_trajectory=False,
                   sink=lambda leaf, _t, data: out.setdefault(leaf, []).append(data))
    states = {k for k in out if k.startswith("state/")}  # the snapshot at tick 0
    assert states == {"state/world"} | {f"state/{r}" for r in [*sc.follower_ids, "leader"]}
    assert set(out) == {"clock", "notes", "cmds", "path/leader", "event/start",
                        "event/done"} | {k for k in out if k.startswith("event/")} | states
    ticks = len(out["clock"])
    assert len(out["notes"]) == len(out["cmds"]) == ticks == 21
    for k in range(ticks):
        clock = codec.decode(out["clock"][k])
        notes, cmds = codec.decode(out["notes"][k]), codec.decode(out["cmds"][k])
        assert clock["tick"] == notes["tick"] == cmds["tick"] == k
        assert clock["t"] == notes["t"] == cmds["t"]
        assert [r for r, _ in cmds["cmds"]] == list(clock["poses"])
        # from tick 1 on every robot has a note: the tick of the command that moved it
        assert list(notes["notes"]) == (list(clock["poses"]) if k else [])
        for _robot, data in cmds["cmds"]:
            cmd = codec.decode(data)
            assert (cmd["tick"], cmd["t"]) == (k, clock["t"])
        assert all(n["cmd_tick"] == k - 1 for n in notes["notes"].values())
