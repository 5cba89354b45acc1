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
        run_in_process(sc, 0, keep_trajectory=False, per_tick=not recording.mirror.per_robot,
                       sink=lambda leaf, t, data, r=recording, k=known:
                       r.record("swarm/x/" + leaf, data, t if k else None))
        writer.finish()
        logs[known] = records(path)
    assert logs[True] == logs[False]
    topics = {topic for topic, *_ in logs[True]}
    per_robot = which == "exp7"  # ≤ 64 robots: per robot; 71: per tick
    assert ("swarm/x/pose/f1" in topics and "swarm/x/cmd/f1" in topics) == per_robot
    assert ("swarm/x/poses" in topics and "swarm/x/cmds" in topics) != per_robot
    assert ("/foxglove/pose/f1" in topics) == per_robot


def test_a_run_logged_per_tick_holds_every_robots_pose_and_command_once_a_tick(tmp_path):
    """71 robots: two records a tick (poses, cmds) hold what 142 per-robot ones did."""
    from swarm.bus import codec

    doc = grid_scenario(70)
    sc = dataclasses.replace(to_scenario(parse_config(doc)), max_time_s=1.0)
    per_robot: dict[str, list[bytes]] = {}
    per_tick: dict[str, list[bytes]] = {}
    for out, flag in ((per_robot, False), (per_tick, True)):
        run_in_process(sc, 0, keep_trajectory=False, per_tick=flag,
                       sink=lambda leaf, _t, data, o=out: o.setdefault(leaf, []).append(data))
    assert per_tick["clock"] == per_robot["clock"]
    states = {k for k in per_robot if k.startswith("state/")}  # the snapshot at tick 0
    assert states == {"state/world"} | {f"state/{r}" for r in [*sc.follower_ids, "leader"]}
    assert set(per_tick) == {"clock", "poses", "cmds", "path/leader", "event/start",
                             "event/done"} | {k for k in per_robot if k.startswith("event/")} \
        | states
    ticks = len(per_tick["clock"])
    assert len(per_tick["poses"]) == len(per_tick["cmds"]) == ticks == 21
    for k in range(ticks):
        clock = codec.decode(per_tick["clock"][k])
        poses, cmds = codec.decode(per_tick["poses"][k]), codec.decode(per_tick["cmds"][k])
        assert poses["tick"] == cmds["tick"] == k
        assert [r for r, _ in cmds["cmds"]] == list(clock["poses"]) == list(poses["robots"])
        for robot, data in cmds["cmds"]:  # the very bytes of the per-robot channels
            assert data == per_robot[f"cmd/{robot}"][k]
        for robot, body in poses["robots"].items():
            assert codec.pose_msg_of_body(k, poses["t"], body) == per_robot[f"pose/{robot}"][k]
