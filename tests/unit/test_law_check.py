"""``swarm law check`` and ``swarm law list`` (docs/laws.md, "Check your law"): the
built-ins pass, each law of tests/fixtures/laws/misbehaving_laws.py fails with the
finding that names its fault, the command's exit codes, and the list shows a law a
package installs (a dist-info on sys.path, as pip leaves one)."""

from __future__ import annotations

import dataclasses
import re
import sys

import pytest

from swarm.cli import main
from swarm.config import load_config, to_scenario, with_law
from swarm.model.laws.check import CHECKS, all_pass, check_law
from swarm.model.laws.registry import BUILTINS
from swarm.model.scenario import LawSpec
from swarm.runner.lawcheck import record_observations
from tests.conftest import CONFIGS, ROOT

FIXTURES = ROOT / "tests" / "fixtures" / "laws"
README = ROOT / "README.md"


@pytest.fixture(scope="module")
def exp7():
    """exp7 on apf, and the observations f1 gets in its first 5 s."""
    sc = to_scenario(with_law(load_config(CONFIGS / "exp7.toml"), "apf"))
    return sc, record_observations(sc, 0, "f1", 5.0)


@pytest.fixture
def on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(FIXTURES))
    yield
    sys.modules.pop("misbehaving_laws", None)


def verdicts(findings):
    return {f.name: f.ok for f in findings}


def failed(findings):
    return {f.name: f.detail for f in findings if f.ok is False}


def test_the_observations_are_a_runs_tick_by_tick(exp7):
    sc, seen = exp7
    assert [o.tick for o in seen] == list(range(101))  # 5 s at 0.05 s, tick 0 included
    assert {o.robot_id for o in seen} == {"f1"} and seen[0].me == sc.followers[0].start
    assert seen[50].me != seen[0].me  # the robots moved under apf


@pytest.mark.parametrize("name", list(BUILTINS))
def test_the_builtins_pass_every_check(exp7, name):
    sc, seen = exp7
    findings = check_law(sc, "f1", LawSpec(name), seen)
    assert [f.name for f in findings] == list(CHECKS)
    assert all(f.ok for f in findings), failed(findings)


@pytest.mark.parametrize(("law", "check", "words"), [
    ("Raises", "raises", "tick 40: ZeroDivisionError: float division by zero "
     "(misbehaving_laws.py:"),
    ("NaN", "finite", "tick 40: returned v = nan"),
    ("WrongType", "returns", "tick 40: returned 'fast', not (v, omega)"),
    ("ReadsMissing", "fields", "tick 40: it reads obs.velocity, which an observation has not"),
    ("Unseeded", "agrees", "tick 40: the first said ("),
    ("GlobalTick", "fresh", "tick 40: it said (0, 0) where the first said ("),
    ("Float32", "returns", "returned v = np.float32("),
    ("ForgetfulState", "restores", "restored from state() at tick 50 it said ("),
])
def test_each_bad_law_fails_the_check_that_names_its_fault(exp7, on_path, law, check, words):
    sc, seen = exp7
    findings = check_law(sc, "f1", LawSpec(f"misbehaving_laws:{law}"), seen)
    bad = failed(findings)
    assert check in bad and words in bad[check], bad
    assert not all_pass(findings)


def test_only_the_fault_fails():
    """Each bad law fails its check and no other (the fresh check of a law that
    disagrees with itself fails too: it cannot agree with a third either)."""
    expected = {"Raises": {"raises"}, "NaN": {"finite"}, "WrongType": {"returns"},
                "ReadsMissing": {"fields"}, "Unseeded": {"agrees", "fresh"},
                "GlobalTick": {"fresh"}, "Float32": {"returns"},
                "ForgetfulState": {"restores"}}
    sc = to_scenario(with_law(load_config(CONFIGS / "exp7.toml"), "apf"))
    seen = record_observations(sc, 0, "f1", 2.5)
    sys.path.insert(0, str(FIXTURES))
    try:
        for law, checks in expected.items():
            findings = check_law(sc, "f1", LawSpec(f"misbehaving_laws:{law}", {"at": 20}), seen)
            assert set(failed(findings)) == checks, (law, failed(findings))
    finally:
        sys.path.remove(str(FIXTURES))
        sys.modules.pop("misbehaving_laws", None)


def test_numpy_float64_passes_and_says_what_the_run_does(exp7, on_path):
    sc, seen = exp7
    findings = check_law(sc, "f1", LawSpec("misbehaving_laws:Float64"), seen)
    assert all_pass(findings), failed(findings)
    returns = next(f for f in findings if f.name == "returns")
    assert "tuple(numpy.float64, float)" in returns.detail
    assert "a run takes it as (float(v), float(omega))" in returns.detail


def test_a_call_over_the_deadline_fails_cost_and_the_law_is_fed_no_more(exp7, on_path):
    sc, seen = exp7
    sc = dataclasses.replace(sc, tick_deadline_s=0.01)
    findings = check_law(sc, "f1", LawSpec("misbehaving_laws:Slow",
                                           {"at": 3, "sleep_s": 0.02}), seen)
    assert set(failed(findings)) == {"cost"}
    assert re.match(r"tick 3: a call took 0\.0\d+ s, over sim\.tick_deadline_s = 0\.01 s",
                    failed(findings)["cost"])


def test_a_law_slower_than_the_budget_is_fed_less_and_says_so(exp7, on_path):
    sc, seen = exp7
    findings = check_law(sc, "f1", LawSpec("misbehaving_laws:Slow",
                                           {"at": 0, "sleep_s": 0.002}), seen, budget_s=0.02)
    cost = next(f for f in findings if f.name == "cost")
    assert cost.ok and re.search(r"fed \d+ of 101 observations: the check's 0\.02 s ran out",
                                 cost.detail), cost.detail


# -- the command ---------------------------------------------------------------------------
def law_check(capsys, monkeypatch, *argv):
    monkeypatch.setenv("COLUMNS", "200")
    code = main(["law", "check", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_a_law_that_passes_exits_0_with_a_line_per_check(capsys, monkeypatch):
    code, out, _ = law_check(capsys, monkeypatch, "lphi", "--config",
                             str(CONFIGS / "exp1.toml"), "--seconds", "2")
    assert code == 0, out
    assert f"law lphi on f1 of {CONFIGS / 'exp1.toml'}: fed the 41 observations" in out
    for name in CHECKS:
        assert re.search(rf"^PASS\s+{name}\s", out, re.M), out
    assert out.rstrip().endswith("all 9 checks pass")


def test_a_law_that_fails_exits_1_naming_the_checks(capsys, monkeypatch, on_path):
    code, out, _ = law_check(capsys, monkeypatch, "misbehaving_laws:Unseeded", "--config",
                             str(CONFIGS / "exp1.toml"), "--robot", "f1")
    assert code == 1, out
    assert re.search(r"^FAIL\s+agrees\s+tick 40: the first said", out, re.M), out
    assert out.rstrip().endswith("2 of 9 checks fail: agrees, fresh")


@pytest.mark.parametrize(("argv", "words"), [
    (["nope"], "swarm: error: NAME: unknown law 'nope': not a built-in"),
    (["no_such_module_here:Law"], "swarm: error: NAME: law 'no_such_module_here:Law': "
     "cannot import no_such_module_here: ModuleNotFoundError"),
    (["lphi", "--config", "{tmp}/lphi.toml"], "swarm: error: NAME: lphi: parameter 'k1' "
     "must be finite and > 0"),
    (["apf", "--config", "{tmp}/none.toml"], "swarm: error: {tmp}/none.toml: cannot read"),
    (["apf", "--robot", "f9"], "swarm: error: --robot: 'f9' is no follower of "),
    (["apf", "--seconds", "0"], "swarm: error: --seconds: must be > 0"),
])
def test_bad_input_is_one_line_exit_2(capsys, monkeypatch, tmp_path, argv, words):
    (tmp_path / "lphi.toml").write_text((CONFIGS / "exp1.toml").read_text()
                                        + '\n[laws.params.lphi]\nk1 = -1.0\n')
    monkeypatch.chdir(ROOT)  # the default config is configs/exp7.toml here
    code, out, err = law_check(capsys, monkeypatch, *[a.format(tmp=tmp_path) for a in argv])
    assert code == 2, out + err
    assert len(err.strip().splitlines()) == 1 and err.startswith(
        words.format(tmp=tmp_path)), err


def test_the_readme_law_passes_the_check(capsys, monkeypatch, tmp_path):
    """The README's law, written as the README says (mymod.py), checked as it says."""
    readme = README.read_text(encoding="utf-8")
    section = readme.split("\n## Your own law\n", 1)[1].split("\n## ", 1)[0]
    (tmp_path / "mymod.py").write_text(section.split("```python\n", 1)[1].split("```", 1)[0])
    assert "swarm law check mymod:MyLaw" in section
    assert "swarm up configs/exp7.toml --law mymod:MyLaw" in section
    monkeypatch.chdir(tmp_path)
    (tmp_path / "configs").mkdir()
    (tmp_path / "configs" / "exp7.toml").write_text((CONFIGS / "exp7.toml").read_text())
    try:
        code, out, err = law_check(capsys, monkeypatch, "mymod:MyLaw")
    finally:
        sys.modules.pop("mymod", None)
    assert code == 0, out + err


# -- swarm law list ----------------------------------------------------------------------
def test_the_list_shows_the_builtins_and_an_installed_law(capsys, monkeypatch, tmp_path):
    dist = tmp_path / "site" / "swarm_extra_laws-1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: swarm-extra-laws\n"
                                   "Version: 1.0\n")
    (dist / "entry_points.txt").write_text("[swarm.laws]\nwiggle = extra_laws:Wiggle\n")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    monkeypatch.setenv("COLUMNS", "200")
    assert main(["law", "list"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"^apf\s+built-in\s+swarm\.model\.laws\.apf:ApfLaw\s+apf: the paper's",
                     out, re.M), out
    assert re.search(r"^lphi\s+built-in", out, re.M) and re.search(r"^consensus\s", out, re.M)
    assert re.search(r"^wiggle\s+entry point\s+extra_laws:Wiggle\s+from swarm-extra-laws",
                     out, re.M), out
