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
from swarm.run.inprocess import run_in_process
from swarm.run.scenarios import grid_scenario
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
    topics = {topic for topic, *_ in logs[True]}
    assert "swarm/x/pose/f1" in topics and "swarm/x/cmd/f1" in topics
    assert ("/foxglove/pose/f1" in topics) == (which == "exp7")  # ≤ 64 robots only
