"""Dotted-key changes to a config (``swarm up --set``, the API's ``overrides``) and the
trajectory recorder behind the API's Result."""

from __future__ import annotations

import numpy as np
import pytest

from swarm.config import ConfigError, load_config, parse_assignment, with_overrides
from swarm.model.trajectory import TrajectoryRecorder
from tests.conftest import CONFIGS


@pytest.mark.parametrize(("text", "expected"), [
    ("apf.k_att=0.9", ("apf.k_att", 0.9)), ("laws.default=lphi", ("laws.default", "lphi")),
    ("sim.seed=3", ("sim.seed", 3)), ("apf.align_heading=false", ("apf.align_heading", False)),
    ("world.bounds=[0, 0, 9, 9]", ("world.bounds", [0, 0, 9, 9])),
    ('name="a b"', ("name", "a b")),
])
def test_an_assignment_is_a_key_and_a_toml_value(text, expected):
    assert parse_assignment(text) == expected


@pytest.mark.parametrize("text", ["apf.k_att", "=1", ""])
def test_an_assignment_without_a_key_or_value_is_refused(text):
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        parse_assignment(text)


def test_overrides_set_tables_and_list_entries_and_are_validated():
    cfg = load_config(CONFIGS / "exp7.toml")
    changed = with_overrides(cfg, {"apf.k_att": 0.9, "followers.1.phi": 0.25,
                                   "faults.latency_s": 0.1})
    assert (changed.apf.k_att, changed.followers[1].phi, changed.faults.latency_s) == \
        (0.9, 0.25, 0.1)
    assert with_overrides(cfg, {}) is cfg
    for bad, words in (({"apf.nope": 1}, "--set: apf.nope: unknown key"),
                       ({"apf.k_att": "x"}, "--set: apf.k_att: "),
                       ({"followers.4.d": 1.0}, "--set: followers.4.d: followers has 4"),
                       ({"name.x": 1}, "--set: name.x: name is a value"),
                       ({"apf..k": 1}, "no dotted key")):
        with pytest.raises(ConfigError) as err:
            with_overrides(cfg, bad)
        assert words in str(err.value)


def test_the_recorder_grows_with_joins_and_pads_with_nan():
    rec = TrajectoryRecorder()
    rec.record(0, 0.0, {"leader": (0.0, 0.0, 0.0), "f1": (1.0, 1.0, 0.5)})
    rec.record_commands({"leader": (0.3, 0.1)})
    rec.record(1, 0.05, {"leader": (0.1, 0.0, 0.0), "f1": (1.0, 1.1, 0.5),
                         "j": (2.0, 2.0, 1.0)})
    assert rec.robot_ids == ["leader", "f1", "j"] and rec.ticks == [0, 1]
    poses, commands = rec.array(), rec.commands()
    assert poses.shape == (2, 3, 3) and np.isnan(poses[0, 2]).all()
    assert poses[1, 2].tolist() == [2.0, 2.0, 1.0]
    assert commands[0, 0].tolist() == [0.3, 0.1] and np.isnan(commands[0, 1]).all()
    assert np.isnan(commands[1]).all()  # no commands were recorded for tick 1
    with pytest.raises(ValueError, match="order world holds them"):
        rec.record(2, 0.1, {"f1": (0.0, 0.0, 0.0), "leader": (0.0, 0.0, 0.0),
                            "j": (0.0, 0.0, 0.0), "k": (0.0, 0.0, 0.0)})
