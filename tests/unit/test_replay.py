"""``swarm replay``: one robot's controller run again on the observations its log holds
gives the logged commands to the bit (every robot, both log layouts, under faults and
pose noise, a scheduled and a hand join); a law that differs is caught at the tick it
first differs; a log or robot that cannot be replayed is one line, exit 2."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from swarm.cli import main
from swarm.config import config_toml, parse_config, to_scenario
from swarm.logs.recover import recover
from swarm.logs.replay import replay_log
from swarm.logs.writer import Recording, RunLogWriter, write_run_metadata
from swarm.model.controllers import plan_for
from swarm.model.lockstep import Lockstep, run_lockstep
from swarm.model.replay import Sent, compare
from swarm.model.runtime import follower_observer
from swarm.model.scenario import Slot
from swarm.runner.inprocess import DirectIO, make_controllers
from tests.unit.runlogs import LAYOUTS, exp7_doc, rewrite_log, write_log

ROBOTS = ("leader", "f1", "f2", "f3", "f4", "late")
#: The tick at which the perturbed law of :func:`perturbed_law` is off by 1e-12 m/s.
PERTURBED_AT = 37


def faulty_doc(per_tick: bool) -> dict:
    """exp7 for 4 s with a joiner at 1 s, latency, jitter and dropout on every link, and
    pose noise: every source of a command's dependence on the run at once."""
    doc = exp7_doc(4.0, per_tick=per_tick, latency_s=0.1, jitter_s=0.03, dropout=0.2)
    doc["noise"] = {"pose_sigma_m": 0.02, "heading_sigma_rad": 0.01}
    return doc


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    base = tmp_path_factory.mktemp("replay")
    out = {"clean": write_log(base / "clean.mcap", exp7_doc(4.0))}
    for layout in LAYOUTS:  # today's, and layout 1 per robot and per tick
        out[layout] = write_log(base / f"{layout}.mcap", faulty_doc(layout == "per_tick"),
                                seed=3, layout=layout)
    return out


@pytest.mark.parametrize("log", ["clean", *LAYOUTS])
@pytest.mark.parametrize("robot", ROBOTS)
def test_every_robot_replays_identical(logs, log, robot):
    r = replay_log(logs[log], robot)
    c = r.comparison
    assert c.identical and c.first is None and c.differing == 0, c.first
    assert c.compared == (81 if robot != "late" else 61)  # 4 s of 0.05 s; the joiner's 3 s
    assert r.joined == ("scheduled join" if robot == "late" else "config")
    assert not r.what_if and r.law == ("go-to-pose" if robot == "leader" else "apf")
    if log != "clean":  # the fault layer acted, and the replay did the same
        assert any(s.rx is not None for s, _ in c.pairs) or robot == "leader"
        assert any(s.obs_tick is not None and s.obs_tick < s.tick - 1 for s, _ in c.pairs)


def test_a_wrong_seed_is_not_identical(logs, tmp_path):
    """The replay depends on the seed (the fault and noise draws): the check can fail."""
    path = tmp_path / "seed.mcap"
    write_log(path, faulty_doc(False), seed=4)
    reseeded = tmp_path / "reseeded.mcap"
    copy_log(path, reseeded, seed="3")
    assert replay_log(path, "f2").comparison.identical
    c = replay_log(reseeded, "f2").comparison
    assert not c.identical and c.first is not None


def test_another_law_differs_from_the_first_tick_it_commands_otherwise(logs, capsys):
    r = replay_log(logs["clean"], "f2", "lphi")
    c = r.comparison
    assert r.what_if and r.law == "lphi" and c.first is not None
    first = c.first
    # every tick before the first reported one gave the same command, that one did not
    before = [(a, b) for a, b in c.pairs if a.tick < first.logged.tick]
    assert all((a.v, a.omega) == (b.v, b.omega) for a, b in before)
    assert (first.logged.v, first.logged.omega) != (first.replayed.v, first.replayed.omega)
    assert first.fields and set(first.fields) <= {"v", "omega"}  # the same observations
    assert c.max_dv[0] > 0 and c.max_domega[0] > 0
    rc = main(["replay", str(logs["clean"]), "--robot", "f2", "--law", "lphi"])
    out = capsys.readouterr().out
    assert rc == 1
    assert f"differs from tick {first.logged.tick}" in out and "|Δv|" in out


@pytest.fixture
def perturbed_law(tmp_path, monkeypatch):
    """A law module on sys.path: apf, but 1e-12 m/s faster at tick PERTURBED_AT."""
    (tmp_path / "replay_perturbed_law.py").write_text(
        "from swarm.model.laws.apf import ApfLaw\n\n\n"
        "class Perturbed(ApfLaw):\n"
        "    def command(self, obs):\n"
        "        v, omega = super().command(obs)\n"
        f"        return (v + 1e-12, omega) if obs.tick == {PERTURBED_AT} else (v, omega)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    return "replay_perturbed_law:Perturbed"


@pytest.mark.parametrize("log", ["clean", "layout3", "per_tick"])
def test_a_law_off_by_a_hair_is_caught_at_its_tick(logs, perturbed_law, log):
    c = replay_log(logs[log], "f3", perturbed_law).comparison
    assert c.first is not None and c.differing == 1
    assert c.first.logged.tick == PERTURBED_AT and c.first.fields == ("v",)
    assert 0 < abs(c.first.dv) < 1e-11 and c.first.domega == 0.0


def test_the_summary_and_figure_of_an_identical_replay(logs, tmp_path, capsys):
    figure = tmp_path / "f1"
    rc = main(["replay", str(logs["per_tick"]), "--robot", "f1", "--plot", str(figure)])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "identical" in out and "seed 3" in out
    assert (tmp_path / "f1.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"wrote {tmp_path / 'f1.png'}" in out


class HandJoin(DirectIO):
    """An in-process run in which ``robot`` joins by hand (as ``swarm join`` asks world)
    at tick ``at``, driven by the run's default law, as a joiner's controller is."""

    def __init__(self, lockstep, controllers, path, sink, robot, at, start, slot):
        super().__init__(lockstep, controllers, path, sink, None, False)
        self.join = (robot, at, start, slot)

    def after_step(self, lockstep):
        robot, at, start, slot = self.join
        if lockstep.tick == at:
            lockstep.spawn(robot, start, slot)


def hand_join_log(path: Path, seed: int = 2) -> Path:
    doc = exp7_doc(3.0, latency_s=0.05, dropout=0.1)
    doc.pop("events")
    cfg = parse_config(doc, "test")
    sc, text = to_scenario(cfg), config_toml(cfg)
    slot = Slot(2.5, -0.5236)
    writer = RunLogWriter(path)
    try:
        write_run_metadata(writer, "test-1-abcdef", "test.toml", seed, text)
        recording = Recording(writer, text)
        route = plan_for(sc)
        lockstep = Lockstep(sc, seed)
        controllers = [*make_controllers(sc, route, seed),
                       follower_observer(sc, "j1", seed, slot, sc.default_law)]
        io = HandJoin(lockstep, controllers, route,
                      lambda leaf, t, data: recording.record(f"swarm/test-1-abcdef/{leaf}",
                                                             data, t),
                      "j1", 20, (-2.5, 3.5, 0.0), slot)
        run_lockstep(lockstep, io)
    finally:
        writer.finish()
    return path


def test_a_robot_that_joined_by_hand_replays_identical(tmp_path):
    path = hand_join_log(tmp_path / "hand.mcap")
    r = replay_log(path, "j1")
    assert r.joined == "join by hand" and r.law == "apf"
    assert r.comparison.identical and r.comparison.compared == 41  # ticks 20 … 60 of 3 s
    assert r.first_tick == 20


def test_replay_reads_a_recovered_log(logs, tmp_path):
    """A log cut mid-run is refused (one line, below); ``swarm log recover`` makes one of
    the ticks it holds, and those replay identical."""
    cut = tmp_path / "cut.mcap"
    data = logs["per_robot"].read_bytes()
    cut.write_bytes(data[:len(data) * 2 // 3])
    fixed = recover(cut, tmp_path / "fixed.mcap").out
    c = replay_log(fixed, "f1").comparison
    assert c.identical and 0 < c.compared < 81


def copy_log(src: Path, dst: Path, keep_config: bool = True, seed: str | None = None,
             config: str | None = None) -> Path:
    """A copy of a log, without its config metadata unless ``keep_config``, or saying
    another ``seed`` or ``config`` (TOML)."""
    def metadata(name: str, meta: dict[str, str]) -> dict[str, str] | None:
        if name == "config" and not keep_config:
            return None
        if name == "swarm" and seed is not None:
            meta["seed"] = seed
        if name == "config" and config is not None:
            meta["toml"] = config
        return meta
    return rewrite_log(src, dst, metadata)


@pytest.mark.parametrize(("make", "argv", "expected"), [
    (None, ["--robot", "f9"], "swarm: error: --robot: 'f9' is not in {log} (its robots: "
                              "leader, f1, f2, f3, f4, late)"),
    ("cut", ["--robot", "f1"], "swarm: error: {log}: the log was not finished (no summary"),
    ("no_config", ["--robot", "f1"], "swarm: error: {log}: the log has no config in its "
                                     "metadata"),
    ("bad_seed", ["--robot", "f1"], "swarm: error: {log}: metadata swarm.seed: 'x' is no seed"),
    (None, ["--robot", "leader", "--law", "lphi"], "swarm: error: --law: the leader runs no "
                                                   "follower law"),
    (None, ["--robot", "f1", "--law", "nope"], "swarm: error: --law: unknown law 'nope'"),
    (None, ["--robot", "f1", "--plot", "{tmp}/a.xyz"], "swarm: error: --plot: {tmp}/a.xyz: "
                                                       "matplotlib writes no .xyz"),
    (None, ["--robot", "f1", "--plot", "{tmp}"], "swarm: error: --plot: {tmp} is a folder"),
    ("missing", ["--robot", "f1"], "swarm: error: {log}: no such file"),
    ("garbage", ["--robot", "f1"], "swarm: error: {log}: not an MCAP file"),
], ids=["no-robot", "truncated", "no-config", "bad-seed", "leader-law", "unknown-law",
        "plot-format", "plot-folder", "missing", "garbage"])
def test_bad_input_is_one_line_and_exit_2(logs, tmp_path, capsys, make, argv, expected):
    log = logs["clean"]
    if make == "cut":
        log = tmp_path / "cut.mcap"
        log.write_bytes(logs["clean"].read_bytes()[:20_000])
    elif make == "no_config":
        log = copy_log(logs["clean"], tmp_path / "bare.mcap", keep_config=False)
    elif make == "bad_seed":
        log = copy_log(logs["clean"], tmp_path / "seed.mcap", seed="x")
    elif make == "missing":
        log = tmp_path / "none.mcap"
    elif make == "garbage":
        log = tmp_path / "garbage.mcap"
        log.write_bytes(b"not a log at all")
    rc = main(["replay", str(log), *(a.format(tmp=tmp_path) for a in argv)])
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert rc == 2, captured.out + err
    assert len(err.splitlines()) == 1, err
    assert err.startswith(expected.format(log=log, tmp=tmp_path)), err
    assert not list(tmp_path.glob("*.png")) and not list(tmp_path.glob("*.xyz"))


def test_compare_counts_what_only_one_side_has():
    logged = {k: Sent(k, k * 0.05, 0.1, 0.0, k) for k in (0, 1, 2, 5)}
    replayed = [Sent(k, k * 0.05, 0.1, -0.0 if k == 2 else 0.0, k) for k in (0, 1, 2, 3)]
    c = compare(logged, replayed)
    assert (c.compared, c.unlogged, c.unreplayed) == (3, 1, 1)
    assert c.first is not None and c.first.logged.tick == 2 and c.first.fields == ("omega",)
    assert not c.identical  # -0.0 is not 0.0: the bits differ


def test_the_replay_builds_the_config_the_log_holds(tmp_path):
    """A run with other gains replays identical: its controller is built from the log's
    config; the same log saying the file's gains is not."""
    doc = exp7_doc(2.0)
    doc["apf"] = {**doc.get("apf", {}), "k_att": 0.7}
    path = write_log(tmp_path / "gains.mcap", doc)
    assert replay_log(path, "f1").comparison.identical
    other = config_toml(parse_config(exp7_doc(2.0), "t"))
    assert tomllib.loads(other)["apf"]["k_att"] != 0.7
    told = copy_log(path, tmp_path / "told.mcap", config=other)
    assert not replay_log(told, "f1").comparison.identical
