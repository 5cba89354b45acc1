"""``swarm log diff A B``: where two runs part (tick, channel, robot, fields), each robot's
distance between them over time, exit 0 identical / 1 not / 2 bad input; and the strict
check of the determinism tests (:func:`first_difference`) it is built beside."""

from __future__ import annotations

import math

import pytest

from swarm.cli import main
from swarm.logs.compare import divergence, first_difference
from swarm.logs.diff import diff_runs, load_run
from tests.unit.runlogs import exp7_doc, write_log

#: The tick at which follower f3's law of the "perturbed" run is off by 1e-12 m/s.
PERTURBED_AT = 23


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    base = tmp_path_factory.mktemp("diff")
    (base / "diff_perturbed_law.py").write_text(
        "from swarm.model.laws.apf import ApfLaw\n\n\n"
        "class Perturbed(ApfLaw):\n"
        "    def command(self, obs):\n"
        "        v, omega = super().command(obs)\n"
        f"        return (v + 1e-12, omega) if obs.tick == {PERTURBED_AT} else (v, omega)\n")
    patch = pytest.MonkeyPatch()
    patch.syspath_prepend(str(base))
    try:
        perturbed = exp7_doc(3.0, latency_s=0.05)
        perturbed["followers"][2]["law"] = "diff_perturbed_law:Perturbed"
        out = {
            "a": write_log(base / "a.mcap", exp7_doc(3.0, latency_s=0.05)),
            "again": write_log(base / "again.mcap", exp7_doc(3.0, latency_s=0.05)),
            "per_tick": write_log(base / "per_tick.mcap", exp7_doc(3.0, latency_s=0.05),
                                  layout="per_tick"),
            "per_robot": write_log(base / "per_robot.mcap", exp7_doc(3.0, latency_s=0.05),
                                   layout="per_robot"),
            "perturbed": write_log(base / "perturbed.mcap", perturbed),
            "longer": write_log(base / "longer.mcap", exp7_doc(3.5, latency_s=0.05)),
            # a log that begins at tick 20, as a fork of the run at t = 1 s does
            "late_start": write_log(base / "late.mcap", exp7_doc(3.0, latency_s=0.05),
                                    drop=lambda leaf, t: t < 1.0 - 1e-9),
        }
    finally:
        patch.undo()
    return out


def test_a_run_and_its_rerun_are_identical(logs, capsys):
    assert first_difference(logs["a"], logs["again"]) is None
    rc = main(["log", "diff", str(logs["a"]), str(logs["again"])])
    out = capsys.readouterr().out
    assert rc == 0 and "identical" in out


@pytest.mark.parametrize(("a", "b"), [("a", "per_tick"), ("a", "per_robot"),
                                      ("per_tick", "per_robot")])
def test_the_layout_does_not_part_two_runs_but_the_strict_check_sees_it(logs, a, b):
    assert divergence(logs[a], logs[b]) is None
    assert first_difference(logs[a], logs[b]).startswith("channels differ")


def test_a_law_off_by_a_hair_parts_the_runs_at_its_tick(logs, capsys, tmp_path):
    d = diff_runs(load_run(logs["a"]), load_run(logs["perturbed"]))
    p = d.divergence
    assert p is not None
    assert (p.tick, p.channel, p.robot) == (PERTURBED_AT, "cmd/f3", "f3")
    assert [name for name, _a, _b in p.fields] == ["v_lin"]
    (_name, va, vb), = p.fields
    assert 0 < vb - va < 1e-11
    f3 = dict(zip(d.ticks, d.distance_m["f3"], strict=True))
    # its command reaches world 0.05 s (a tick) later and moves it from that tick on
    assert f3[PERTURBED_AT + 1] == 0.0 and f3[PERTURBED_AT + 2] > 0.0
    assert set(d.distance_m["leader"]) == {0.0}  # the leader sees no follower
    assert first_difference(logs["a"], logs["perturbed"]) == p.describe()
    figure = tmp_path / "apart.svg"
    rc = main(["log", "diff", str(logs["a"]), str(logs["perturbed"]), "-o", str(figure)])
    out = capsys.readouterr().out
    assert rc == 1
    assert f"they part at tick {PERTURBED_AT} (t = 1.15 s): cmd/f3" in out
    assert "v_lin" in out and "apart from t (s)" in out
    assert figure.read_text().lstrip().startswith("<?xml")


def test_a_longer_run_parts_where_the_shorter_ends(logs):
    p = divergence(logs["a"], logs["longer"])
    assert p is not None and (p.tick, p.channel, p.only_in) == (61, "clock", "b")
    assert p.describe() == "tick 61 (t = 3.05 s): clock: only in B"


def test_a_log_that_starts_later_is_compared_from_its_start(logs, capsys):
    d = diff_runs(load_run(logs["a"]), load_run(logs["late_start"]))
    assert d.from_tick == 20 and d.identical and d.ticks[0] == 20
    assert first_difference(logs["a"], logs["late_start"]) is not None  # strict: not equal
    rc = main(["log", "diff", str(logs["late_start"]), str(logs["perturbed"])])
    out = capsys.readouterr().out
    assert rc == 1 and "tick 20: A starts there" in out and f"tick {PERTURBED_AT}" in out


def test_the_distances_are_those_of_the_two_clocks(logs):
    a, b = load_run(logs["a"]), load_run(logs["perturbed"])
    d = diff_runs(a, b)
    k = d.ticks.index(60)
    for robot, values in d.distance_m.items():
        pa, pb = a.clocks[60][1].get(robot), b.clocks[60][1].get(robot)
        assert values[k] == math.dist(pa, pb)
    late = d.distance_m["late"]
    assert math.isnan(late[0]) and not math.isnan(late[-1])  # not there before it joined


@pytest.mark.parametrize(("which", "expected"), [
    ("b_missing", "swarm: error: {b}: no such file"),
    ("b_cut", "swarm: error: {b}: the log was not finished"),
    ("a_cut", "swarm: error: {a}: the log was not finished"),
    ("figure", "swarm: error: -o: {tmp}/d.xyz: matplotlib writes no .xyz"),
])
def test_bad_input_is_one_line_and_exit_2(logs, tmp_path, capsys, which, expected):
    a, b = logs["a"], logs["again"]
    extra = []
    if which == "b_missing":
        b = tmp_path / "none.mcap"
    elif which in ("b_cut", "a_cut"):
        cut = tmp_path / "cut.mcap"
        cut.write_bytes(logs["a"].read_bytes()[:30_000])
        a, b = (a, cut) if which == "b_cut" else (cut, b)
    else:
        extra = ["-o", str(tmp_path / "d.xyz")]
    rc = main(["log", "diff", str(a), str(b), *extra])
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith(expected.format(a=a, b=b, tmp=tmp_path)), err
