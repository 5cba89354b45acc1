"""Metrics of one's own (swarm/model/metric_plugins.py, docs/metrics.md): named in the
config, computed by the lockstep at the end, reported in result.json and the API."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

import swarm
from swarm.config import ConfigError
from swarm.model.metric_plugins import RunTrajectory, compute_metrics, formation_rms_m
from tests.conftest import CONFIGS, ROOT
from tests.results import checked_result

EXP7 = CONFIGS / "exp7.toml"
PLUGINS = '''
import math

def spread(*, trajectory, scenario):
    last = trajectory.poses[-1]
    return {"spread_m": float(math.dist(last[0][:2], last[-1][:2])), "ticks": len(trajectory.ticks)}

def raises(*, trajectory, scenario):
    raise RuntimeError("boom")

def not_a_mapping(*, trajectory, scenario):
    return [1.0]

def infinite(*, trajectory, scenario):
    return {"x": math.inf}

def nan(*, trajectory, scenario):
    return {"nan_m": math.nan}

def clash(*, trajectory, scenario):
    return {"spread_m": 0.0}
'''


@pytest.fixture
def plugins(tmp_path, monkeypatch):
    (tmp_path / "own_metrics.py").write_text(PLUGINS)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "own_metrics"
    sys.modules.pop("own_metrics", None)


def test_the_runs_own_metrics_are_in_its_result(plugins):
    result = swarm.run(EXP7, overrides={"metrics.plugins": [
        "formation_rms", f"{plugins}:spread", f"{plugins}:nan"]})
    assert set(result.metrics) == {"formation_rms_m", "spread_m", "ticks", "nan_m"}
    final = result.trajectory[-1]
    assert result.metrics["spread_m"] == math.dist(final[0][:2], final[-1][:2])
    assert result.metrics["ticks"] == len(result.ticks)
    assert result.metrics["nan_m"] is None  # NaN: not measured
    assert 0 < result.metrics["formation_rms_m"] < 2.0
    assert result.summary.metric_errors == {}
    checked_result(result.summary.to_json_dict())
    assert result.succeeded  # the metrics change nothing of the run


def test_a_run_without_plugins_has_no_metrics_field():
    result = swarm.run(CONFIGS / "exp1.toml")
    assert result.metrics == {} and "metrics" not in result.summary.to_json_dict()


def test_a_plugin_that_fails_spoils_only_itself(plugins):
    names = [f"{plugins}:raises", f"{plugins}:not_a_mapping", f"{plugins}:infinite",
             f"{plugins}:spread", f"{plugins}:clash"]
    result = swarm.run(CONFIGS / "exp1.toml", overrides={"metrics.plugins": names})
    errors = result.summary.metric_errors
    assert set(errors) == {names[0], names[1], names[2], names[4]}
    assert errors[names[0]] == "RuntimeError: boom"
    assert "not a mapping" in errors[names[1]] and "not finite" in errors[names[2]]
    assert "another metric's name" in errors[names[4]]
    assert set(result.metrics) == {"spread_m", "ticks"} and result.succeeded
    checked_result(result.summary.to_json_dict())


@pytest.mark.parametrize(("name", "words"), [
    ("nope", "metrics.plugins[0]: unknown metric 'nope'"),
    ("no_such_module:f", "metrics.plugins[0]: metric 'no_such_module:f': cannot import"),
    ("math:nope", "metrics.plugins[0]: metric 'math:nope': math has no nope"),
])
def test_a_metric_that_cannot_be_had_is_a_config_error(name, words):
    with pytest.raises(ConfigError) as err:
        swarm.load_config(EXP7, overrides={"metrics.plugins": [name]})
    assert words in str(err.value) and "\n" not in str(err.value)


def test_formation_rms_is_the_rms_of_the_followers_errors():
    from swarm.config import load_config, to_scenario

    sc = to_scenario(load_config(EXP7))
    slot = sc.slot_map()["f1"]
    # f1 exactly d behind a still leader: error 0; then 0.3 m too far: error 0.3
    leader = (0.0, 0.0, 0.0)
    on = (-slot[0] * math.cos(slot[1]), slot[0] * math.sin(slot[1]), 0.0)
    off = (-(slot[0] + 0.3) * math.cos(slot[1]), (slot[0] + 0.3) * math.sin(slot[1]), 0.0)
    poses = np.array([[leader, on], [leader, off]])
    run = RunTrajectory(("leader", "f1"), np.array([0, 1]), np.array([0.0, 0.05]), poses, 0.05)
    rms = formation_rms_m(trajectory=run, scenario=sc)["formation_rms_m"]
    assert math.isclose(rms, math.sqrt(0.3 ** 2 / 2), rel_tol=1e-9)
    values, errors = compute_metrics(["formation_rms"], run, sc)
    assert values == {"formation_rms_m": rms} and errors == {}


def test_the_example_metric_runs(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))
    result = swarm.run(EXP7, overrides={
        "metrics.plugins": ["examples.my_metric:closest_followers"]})
    assert result.summary.metric_errors == {}
    assert 0.3 < result.metrics["closest_followers_m"] < 3.0
    assert 0.0 <= result.metrics["closest_followers_t_s"] <= result.sim_time_s
