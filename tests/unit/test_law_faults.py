"""A law that misbehaves never takes the swarm down (docs/laws.md): its robot is
parked with a ``law_fault`` event naming robot, law and reason, the others go on,
and the run ends saying so; bad names and references are one line, exit 2, nothing
written. In-process here; tests/integration/test_laws_distributed.py runs one
distributed."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib

import pytest

from swarm.bus.codec import cmd_msg
from swarm.bus.messages import Rejected, decode_cmd
from swarm.config import parse_config, to_scenario
from swarm.runner.inprocess import run_in_process
from tests.conftest import CONFIGS, ROOT
from tests.tiers import liveness_s

FIXTURES = ROOT / "tests" / "fixtures" / "laws"


@pytest.fixture
def on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(FIXTURES))
    yield
    sys.modules.pop("misbehaving_laws", None)


def exp2_doc() -> dict:
    doc = tomllib.loads((CONFIGS / "exp2.toml").read_text())
    doc.pop("paper")  # its final poses are for exp2's one follower
    return doc


def exp2_with(law: str, params: dict, deadline_s: float = 5.0):
    doc = exp2_doc()
    doc["followers"].append({"id": "bad", "start": [0.0, 3.0, 0.0], "d": 2.0, "phi": -0.6,
                             "law": law, "law_params": params})
    doc.setdefault("sim", {})["tick_deadline_s"] = deadline_s
    return to_scenario(parse_config(doc, "exp2+bad"))


@pytest.mark.parametrize(("law", "params", "deadline_s", "reason"), [
    ("Raises", {"at": 40}, 5.0, "raised ZeroDivisionError: float division by zero"),
    ("NaN", {"at": 40}, 5.0, "returned v = nan"),
    ("WrongType", {"at": 40}, 5.0, "returned 'fast', not (v, omega)"),
    ("Slow", {"at": 40, "sleep_s": 0.2}, 0.05, "over the tick deadline"),
])
def test_a_misbehaving_law_parks_its_robot_and_the_others_go_on(on_path, law, params,
                                                               deadline_s, reason):
    name = f"misbehaving_laws:{law}"
    out = run_in_process(exp2_with(name, params, deadline_s), 0, keep_trajectory=False)
    faults = [e for e in out.events if e["kind"] == "law_fault"]
    assert len(faults) == 1, out.events
    fault = faults[0]
    assert fault["robot"] == "bad" and fault["law"] == name and reason in fault["reason"]
    assert fault["tick"] == params["at"] + 1  # the step after its command of tick `at`
    assert not out.completed
    assert out.reason.startswith(f"converged, but parked: bad (law fault: {name} ")
    assert out.done["parked"] == ["bad"]
    assert out.world.follower_settled("f1")  # the others went on


def test_a_fault_rides_on_every_command_and_world_reads_it():
    data = cmd_msg(7, 0.35, 0.0, 0.0, {"obs_tick": 7, "law_fault": {"law": "x:Y",
                                                                     "reason": "raised E"}})
    cmd = decode_cmd(data, "f1", 6.0, 20.0)
    assert (cmd.law_fault.law, cmd.law_fault.reason) == ("x:Y", "raised E")
    assert decode_cmd(cmd_msg(7, 0.35, 0.0, 0.0, {"obs_tick": 7}), "f1", 6.0, 20.0) \
        .law_fault is None
    for bad, field in (({"law": "x"}, "law_fault.reason"), ("x", "law_fault"),
                       ({"law": "", "reason": "r"}, "law_fault.law"),
                       ({"law": "x", "reason": "r" * 401}, "law_fault.reason")):
        with pytest.raises(Rejected) as err:
            decode_cmd(cmd_msg(7, 0.35, 0.0, 0.0, {"law_fault": bad}), "f1", 6.0, 20.0)
        assert err.value.field == field


def swarm(*args: str, cwd=ROOT, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "swarm.cli", *args], capture_output=True,
                          text=True, cwd=cwd, env=env, timeout=liveness_s(120))


@pytest.mark.integration  # the swarm command, a process of its own
def test_the_cli_ends_non_zero_saying_so_with_result_json_written(tmp_path):
    doc = exp2_doc()
    doc["followers"].append({"id": "bad", "start": [0.0, 3.0, 0.0], "d": 2.0, "phi": -0.6,
                             "law": "misbehaving_laws:Raises", "law_params": {"at": 10}})
    import tomli_w
    config = tmp_path / "exp2bad.toml"
    config.write_text(tomli_w.dumps(doc))
    env = {"PYTHONPATH": f"{FIXTURES}:{ROOT}", "PATH": "/usr/bin:/bin", "COLUMNS": "160"}
    done = swarm("up", str(config), "--in-process", "--no-record", "--out",
                 str(tmp_path / "run"), env=env)
    assert done.returncode == 1, done.stderr
    result = json.loads((tmp_path / "run" / "result.json").read_text())
    assert result["reason"].startswith("converged, but parked: bad (law fault: ")
    assert "law fault" in done.stdout
    assert [e["robot"] for e in result["events"] if e["kind"] == "law_fault"] == ["bad"]


@pytest.mark.integration
@pytest.mark.parametrize(("args", "words"), [
    (["--law", "nope"], "--law: unknown law 'nope'"),
    (["--law", "no_such_module_here:Law"], "--law: law 'no_such_module_here:Law': cannot "
     "import no_such_module_here: ModuleNotFoundError"),
])
def test_a_bad_law_flag_is_one_line_exit_2_nothing_written(tmp_path, args, words):
    out = tmp_path / "run"
    done = swarm("up", str(CONFIGS / "exp1.toml"), "--in-process", "--out", str(out), *args)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], done.stderr
    assert not out.exists()


@pytest.mark.integration
def test_a_reference_cycle_in_a_file_is_one_line_exit_2(tmp_path):
    text = (CONFIGS / "chain.toml").read_text().replace(
        'id = "f1"\n', 'id = "f1"\nreference = "f3"\n')
    config = tmp_path / "cyc.toml"
    config.write_text(text)
    done = swarm("up", str(config), "--in-process", "--out", str(tmp_path / "run"))
    assert done.returncode == 2
    assert done.stderr.strip().endswith("followers[0].reference: the references go round in "
                                        "a cycle: f1 -> f3 -> f2 -> f1"), done.stderr
    assert not (tmp_path / "run").exists()


def test_the_example_law_runs():
    """examples/my_law.py, as its docstring says to run it (it ignores obstacles, so
    exp2 counts its contacts; it converges)."""
    cfg = parse_config({**tomllib.loads((CONFIGS / "exp2.toml").read_text()),
                        "laws": {"default": "examples.my_law:GoToSlot"}}, "exp2")
    out = run_in_process(to_scenario(cfg), 0, keep_trajectory=False)
    assert out.completed, out.reason
