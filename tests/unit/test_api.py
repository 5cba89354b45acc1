"""The Python API (swarm/api.py, docs/api.md) in this process: swarm.load_config,
swarm.run and its Result (the distributed run is tests/integration/test_api.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import swarm
from swarm.config import load_config as load_file
from swarm.config import to_scenario
from swarm.runner.inprocess import run_in_process
from tests.conftest import CONFIGS
from tests.results import checked_result

EXP1 = CONFIGS / "exp1.toml"
EXP7 = CONFIGS / "exp7.toml"
#: exp7 with a follower that joins at t = 12 s (tests/unit/streams.py's join case)
JOIN = {"events": [{"at": 12.0, "join": {"id": "late", "start": [-2.5, 3.5, 0.0],
                                          "d": 2.5, "phi": -0.5236}}]}


@pytest.fixture(scope="module")
def exp7() -> swarm.Result:
    return swarm.run(EXP7)


def test_the_package_gives_the_api_lazily():
    assert swarm.run is swarm.api.run and swarm.load_config is swarm.api.load_config
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = swarm.nope


def test_a_run_is_the_in_process_run(exp7):
    reference = run_in_process(to_scenario(load_file(EXP7)), 0)
    assert exp7.succeeded and exp7.completed and exp7.reason == "converged"
    assert exp7.robot_ids == ("leader", "f1", "f2", "f3", "f4")
    assert exp7.trajectory.shape == (reference.ticks + 1, 5, 3)
    assert np.array_equal(exp7.trajectory, reference.trajectory.as_array())  # bit for bit
    assert exp7.sim_time_s == reference.sim_time_s
    assert exp7.ticks.tolist() == list(range(reference.ticks + 1))
    assert exp7.times_s[-1] == reference.sim_time_s
    assert exp7.out_dir is None
    checked_result(exp7.summary.to_json_dict())


def test_its_robots_carry_the_papers_errors_and_the_transient_metrics(exp7):
    f1 = exp7.robots["f1"]
    assert f1.role == "follower" and f1.reference == "leader"
    assert f1.distance_error_m is not None and f1.distance_error_m < 0.02
    assert f1.iae_distance_m_s is not None and f1.iae_distance_m_s > 0
    assert exp7.robots["leader"].final_pose == tuple(exp7.trajectory[-1, 0])


def test_the_commands_are_what_each_controller_sent(exp7):
    assert exp7.commands.shape == (*exp7.trajectory.shape[:2], 2)
    assert np.isfinite(exp7.commands).all()  # every robot answered every tick
    v_max = load_file(EXP7).apf.v_max
    assert np.abs(exp7.commands[:, 1:, 0]).max() <= v_max


def test_a_joiner_is_nan_before_it_joins_and_its_poses_after():
    config = swarm.load_config(EXP7)
    result = swarm.run(config, overrides={"events": JOIN["events"]})
    assert result.robot_ids[-1] == "late"
    join_tick = round(12.0 / config.sim.dt)
    late = result.trajectory[:, -1]
    assert np.isnan(late[:join_tick]).all() and np.isfinite(late[join_tick:]).all()
    assert np.isnan(result.commands[:join_tick, -1]).all()
    assert len(result.trajectory) > join_tick + 100  # it did not stop at the join
    assert "late" in result.robots


def test_overrides_seed_and_law_are_those_of_the_command_line():
    base = swarm.load_config(EXP1, overrides={"apf.k_att": 0.7, "followers.0.d": 2.5})
    assert base.apf.k_att == 0.7 and base.followers[0].d == 2.5
    short = swarm.run(EXP1, seed=3, law="lphi", overrides={"sim.max_time_s": 5.0})
    assert short.summary.seed == 3 and not short.completed and not short.succeeded
    assert short.reason == "not converged after 5 s"
    assert short.sim_time_s == pytest.approx(5.0)


@pytest.mark.parametrize(("call", "words"), [
    (lambda: swarm.load_config(EXP1, overrides={"apf.nope": 1}), "overrides: apf.nope: "
                                                                  "unknown key"),
    (lambda: swarm.run(EXP1, overrides={"followers.7.d": 1.0}), "overrides: followers.7.d: "),
    (lambda: swarm.run(EXP1, law="nope"), "law: unknown law 'nope'"),
    (lambda: swarm.run(EXP1, seed=-1), "--seed: must be >= 0"),
    (lambda: swarm.load_config(CONFIGS / "nope.toml"), "nope.toml: cannot read"),
    (lambda: swarm.run(EXP1, timeout_s=0), "timeout_s: must be > 0"),
])
def test_bad_input_is_a_config_error_of_one_line(call, words):
    with pytest.raises(swarm.ConfigError) as err:
        call()
    assert words in str(err.value) and "\n" not in str(err.value)


def test_nothing_is_written_unless_asked_for_and_out_holds_the_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    swarm.run(EXP1)
    assert list(tmp_path.iterdir()) == []
    out = tmp_path / "kept"
    result = swarm.run(EXP1, out=out)
    assert result.out_dir == out
    assert sorted(p.name for p in out.iterdir()) == ["config.toml", "result.json"]
    recorded = swarm.run(EXP1, record=True, out=tmp_path / "logged")
    assert (tmp_path / "logged" / "run.mcap").stat().st_size > 0
    assert recorded.summary.mcap == "run.mcap"
    with pytest.raises(swarm.ConfigError, match="earlier run"):
        swarm.run(EXP1, out=out)  # not onto an earlier run's folder


def test_a_run_past_its_timeout_is_stopped_with_its_log_finished(tmp_path):
    from mcap.reader import make_reader

    out = tmp_path / "run"
    # exp7 takes ~1,000 ticks: far more than 0.01 s of wall time on any machine
    with pytest.raises(swarm.RunTimeout, match=r"timeout_s = 0\.01 s") as err:
        swarm.run(CONFIGS / "exp7.toml", record=True, out=out, timeout_s=0.01)
    assert isinstance(err.value, TimeoutError) and err.value.launcher_pid is None
    assert err.value.out_dir == out and err.value.timeout_s == 0.01
    with open(out / "run.mcap", "rb") as f:  # finished: its summary is there
        assert make_reader(f).get_summary() is not None
    assert not (out / "result.json").exists()  # no result of a run that did not end


def test_to_frame_is_the_parquet_exports_table(tmp_path):
    pd = pytest.importorskip("pandas")
    from swarm.cli import main

    result = swarm.run(EXP7, record=True, out=tmp_path / "run")
    frame = result.to_frame()
    assert main(["log", "export", str(tmp_path / "run" / "run.mcap"), "--format", "parquet",
                 "-o", str(tmp_path / "run.parquet")]) == 0
    exported = pd.read_parquet(tmp_path / "run.parquet")
    assert list(frame.columns) == list(exported.columns)
    assert len(frame) == len(exported) == 5 * len(result.ticks)
    for column in frame.columns:
        a, b = frame[column].to_numpy(), exported[column].to_numpy()
        if column == "robot":
            assert list(map(str, a)) == list(map(str, b))
        else:
            assert np.array_equal(a.astype(float), b.astype(float), equal_nan=True), column
    last = frame[frame["tick"] == result.ticks[-1]].set_index("robot")
    f1 = result.robots["f1"]
    assert math.isclose(last.loc["f1", "distance_error_m"], f1.distance_error_m)
