"""A follower outside swarm (docs/protocol.md, "A controller of your own"):
``swarm up configs/exp7.toml --external f2`` starts no process for f2 and waits for
it; ``examples/foreign_follower.py``, run with ``swarm`` made unimportable, drives
it; the run converges, every command of f2 in the log is the example's, and the
poses are those of the in-process run with f2 on examples/my_law.py's law (the same
law) bit for bit."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import time
import tomllib

import tomli_w

from swarm.logs.perrobot import per_robot_messages
from swarm.logs.reader import RunLog
from tests.conftest import CONFIGS
from tests.integration.helpers import (
    ROOT,
    assert_poses_equal_in_process,
    kill_if_running,
    run_swarm,
    start_swarm,
    swarm_env,
)
from tests.tiers import liveness_s

EXAMPLE = ROOT / "examples" / "foreign_follower.py"
#: The example run with every import of swarm failing (an ImportError at once).
WITHOUT_SWARM = ("import runpy, sys; sys.modules['swarm'] = None; sys.argv = sys.argv[1:]; "
                 "runpy.run_path(sys.argv[0], run_name='__main__')")


def test_the_example_imports_nothing_of_swarm():
    tree = ast.parse(EXAMPLE.read_text(encoding="utf-8"))
    imported = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
                for a in n.names} | {n.module.split(".")[0] for n in ast.walk(tree)
                                     if isinstance(n, ast.ImportFrom) and n.module}
    assert imported <= set(sys.stdlib_module_names) | {"zenoh", "msgpack"}, imported


def wait_for_file(path, proc, seconds):
    deadline = time.monotonic() + liveness_s(seconds)
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, f"no {path}"
        time.sleep(0.05)


def test_a_foreign_follower_drives_its_robot_to_convergence(tmp_path):
    out = tmp_path / "run"
    launcher = start_swarm("up", str(CONFIGS / "exp7.toml"), "--external", "f2",
                           "--out", str(out))
    try:
        wait_for_file(out / "run.json", launcher, 30)
        run = json.loads((out / "run.json").read_text())
        follower = subprocess.run([sys.executable, "-c", WITHOUT_SWARM, str(EXAMPLE), str(out),
                                   "f2"], capture_output=True, text=True, cwd=ROOT,
                                  env=swarm_env(), timeout=liveness_s(120))
        stdout, stderr = launcher.communicate(timeout=liveness_s(60))
    finally:
        kill_if_running(launcher)
    assert follower.returncode == 0, follower.stdout + follower.stderr
    assert launcher.returncode == 0, stdout[-2000:] + stderr[-2000:]
    assert (f"swarm: f2 is yours to drive: connect to {run['endpoint']} (run "
            f"{run['run_id']}, ") in stdout
    assert f"declare the token swarm/{run['run_id']}/alive/follower/f2" in stdout
    result = json.loads((out / "result.json").read_text())
    assert result["completed"] and not result["collisions"]
    assert "f2" not in json.loads((out / "pids.json").read_text())  # not a process of ours
    assert not (out / "logs" / "f2.log").exists()
    ticks = result["ticks"]
    assert f"f2 answered {ticks + 1} clocks, up to tick {ticks}" in follower.stdout
    with RunLog(out / "run.mcap") as log:
        cmds = [m.msg for m in per_robot_messages(log, "*/cmd/f2")]
    assert [c["tick"] for c in cmds] == list(range(ticks + 1))
    assert {c["by"] for c in cmds} == {"examples/foreign_follower.py"}
    doc = tomllib.loads((CONFIGS / "exp7.toml").read_text())
    doc["followers"][1]["law"] = "examples.my_law:GoToSlot"  # f2: the example's law
    same = tmp_path / "exp7_f2_my_law.toml"
    same.write_text(tomli_w.dumps(doc))
    assert_poses_equal_in_process(out / "run.mcap", same)
    # its controller puts no snapshots: the log is whole all the same, but no fork
    from swarm.logs.verify import verify
    assert verify(out / "run.mcap").missing is None
    r = run_swarm("up", "--from", str(out / "run.mcap"), "--at", "10", "--in-process",
                  "--out", str(tmp_path / "fork"))
    assert r.returncode == 2 and "holds no state of f2" in r.stderr, r.stderr
