"""Every broken-config class: one line naming file, key and reason; exit 2; nothing written."""

import subprocess
import sys

import pytest

from swarm.cli import main
from tests.conftest import CONFIGS
from tests.tiers import liveness_s

GOOD = """
[world]
obstacles = [[5.5, 5.5], [5.5, 6.5]]
[leader]
start = [1.5, 5.5, 0.0]
goal  = [10.5, 6.5, 0.767]
[[followers]]
start = [-3.5, 7.5, 0.0]
d = 2.5
phi = 0.5236
"""

CASES = {
    "toml_syntax": (GOOD.replace("d = 2.5", "d = = 2.5"), "TOML syntax"),
    "missing_key": (GOOD.replace("goal  = [10.5, 6.5, 0.767]", ""),
                    "leader.goal: required key is missing"),
    "wrong_type": (GOOD.replace("d = 2.5", 'd = "far"'), "followers[0].d: Input should be"),
    "wrong_length": (GOOD.replace("[1.5, 5.5, 0.0]", "[1.5, 5.5]"),
                     "leader.start: List should have at least 3 items"),
    "nan": (GOOD.replace("phi = 0.5236", "phi = nan"),
            "followers[0].phi: Input should be a finite"),
    "negative_distance": (GOOD.replace("d = 2.5", "d = -1.0"),
                          "followers[0].d: Input should be greater than 0"),
    "eq15_gains": (GOOD.replace("goal  = [10.5, 6.5, 0.767]",
                                "goal  = [10.5, 6.5, 0.767]\nk_beta = 0.2"),
                   "leader: gains violate eq. 15: k_beta must be < 0"),
    "start_in_obstacle": (GOOD.replace("start = [1.5, 5.5, 0.0]", "start = [5.5, 5.6, 0.0]"),
                          "leader.start: [5.5, 5.6] is inside an obstacle"),
    "overlapping_starts": (GOOD + "[[followers]]\nstart = [-3.45, 7.5, 0.0]\nd = 2.5\n"
                           "phi = -0.5236\n",
                           "followers[1].start: robot overlaps followers[0].start at the start"),
    "reserved_id": (GOOD.replace("d = 2.5", 'id = "recorder"\nd = 2.5'),
                    "followers: follower ids must be unique and none of leader"),
    "unreachable_goal": (GOOD.replace("[[5.5, 5.5], [5.5, 6.5]]",
                                      "[[9.5, 5.5], [9.5, 6.5], [9.5, 7.5], [10.5, 5.5], "
                                      "[11.5, 5.5], [11.5, 6.5], [11.5, 7.5], [10.5, 7.5]]"),
                         "leader.goal: goal (10.5, 6.5) is unreachable"),
    "unknown_key": (GOOD.replace("phi = 0.5236", "phi = 0.5236\nspeed = 3"),
                    "followers[0].speed: unknown key"),
    "unknown_section": (GOOD + "\n[wrld]\nx = 1\n", "wrld: unknown key"),
    "bool_as_number": (GOOD.replace("d = 2.5", "d = true"), "followers[0].d: Input should be"),
    # the goal (10.5, 6.5, 0.767) puts this slot (d 2.5, phi 0.5236) at (8.07, 5.90), by a
    # corner of the cell (7.5, 6.5)
    "slot_in_obstacle": (GOOD.replace("[[5.5, 5.5], [5.5, 6.5]]", "[[5.5, 5.5], [7.5, 6.5]]"),
                         "followers[0]: its slot at the leader's goal, (8.07, 5.9), is "
                         "inside an obstacle"),
    "slot_off_the_map": (GOOD.replace("d = 2.5", "d = 250.0"),
                         "followers[0]: its slot at the leader's goal"),
    "tiny_step": ("[sim]\ndt = 1e-9\n" + GOOD, "sim.dt: 600 s in steps of 1e-09 s is 6e+11 "
                  "ticks; at most 10,000,000"),
    "event_after_the_end": (GOOD + "[[events]]\nat = 1e308\n[events.join]\nid = \"f9\"\n"
                            "start = [-3.5, 3.5, 0.0]\nd = 1.0\nphi = 0.0\n",
                            "events[0].at: 1e+308 s is after the run's end"),
    "hang_of_nobody": (GOOD + "[[faults.hangs]]\nrobot = \"nosuch\"\nat_s = 1.0\n"
                       "wall_s = 1.0\n", "faults.hangs[0].robot: 'nosuch' is no robot"),
    # a latency near the largest float made a delay of +inf (a review's finding)
    "latency_past_the_cap": (GOOD + "[faults]\nlatency_s = 1.7e308\njitter_s = 1.7e308\n",
                             "faults.latency_s: Input should be less than or equal to "
                             "1000000"),
    "link_jitter_past_the_cap": (GOOD + "[faults.links.\"leader->world\"]\n"
                                 "jitter_s = 2e6\n",
                                 "jitter_s: Input should be less than or equal to 1000000"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_broken_config_one_line_exit_2_nothing_written(case, tmp_path, capsys):
    text, expected = CASES[case]
    cfg = tmp_path / f"{case}.toml"
    cfg.write_text(text)
    out = tmp_path / "out"
    rc = main(["up", str(cfg), "--in-process", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"swarm: error: {cfg}: ")
    assert expected in lines[0]
    assert not out.exists()


def test_missing_file_is_one_line(tmp_path, capsys):
    rc = main(["up", str(tmp_path / "nope.toml"), "--in-process"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "nope.toml: cannot read" in err and len(err.splitlines()) == 1


@pytest.mark.integration
def test_real_process_prints_no_traceback(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(CASES["eq15_gains"][0])
    proc = subprocess.run([sys.executable, "-m", "swarm.cli", "up", str(cfg), "--in-process",
                           "--out", str(tmp_path / "o")], capture_output=True, text=True,
                          timeout=liveness_s(60))
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1


def test_shipped_configs_are_valid():
    from swarm.config import load_config
    for path in sorted(CONFIGS.glob("*.toml")):
        load_config(path)


def test_the_effective_config_reads_back_as_the_config(tmp_path):
    """The nodes ``swarm up`` forks are handed the launcher's own config instead of
    reading ``config.toml`` again (as a node started by hand does): the two must be
    one config, field for field, for every shipped config, with the command line's
    overrides too, and for a generated one."""
    from swarm.config import config_toml, load_config, parse_config, with_fault_overrides
    from swarm.runner.scenarios import grid_scenario
    configs = [load_config(path) for path in sorted(CONFIGS.glob("*.toml"))]
    configs += [with_fault_overrides(configs[0], latency=0.1, jitter=0.02, dropout=0.2,
                                     seed=7, preset="paper", pose_noise=0.01),
                parse_config(grid_scenario(40))]
    for k, cfg in enumerate(configs):
        written = tmp_path / f"{k}.toml"
        written.write_text(config_toml(cfg), encoding="utf-8")
        assert load_config(written) == cfg, cfg.name


BAD_NAMES = ["../../x", "/abs", "a/b", "with space", "hash#", "what?", "dollar$", "star*",
             ".hidden", "-dash-first", "x" * 65, ""]


@pytest.mark.parametrize("name", BAD_NAMES)
def test_unsafe_run_name_is_refused_before_anything_is_written(name, tmp_path, capsys):
    cfg = tmp_path / "named.toml"
    cfg.write_text(f"name = {name!r}\n".replace("'", '"') + GOOD)
    out = tmp_path / "out"
    rc = main(["up", str(cfg), "--in-process", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert err.startswith(f"swarm: error: {cfg}: name: ") and "is not a run name" in err
    assert not out.exists()


def test_a_file_stem_that_is_no_run_name_is_refused(tmp_path, capsys):
    cfg = tmp_path / "my run.toml"
    cfg.write_text(GOOD)
    rc = main(["up", str(cfg), "--in-process", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert f"{cfg}: name: the file's name 'my run' is no run name" in err
    assert not (tmp_path / "o").exists()


def test_out_onto_an_earlier_run_needs_force(tmp_path, capsys):
    cfg = tmp_path / "good.toml"
    cfg.write_text(GOOD)
    out = tmp_path / "out"
    assert main(["up", str(cfg), "--in-process", "--out", str(out)]) == 0
    first = (out / "result.json").read_text()
    capsys.readouterr()
    assert main(["up", str(cfg), "--in-process", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"swarm: error: --out: {out} holds an earlier run (result.json, run.mcap, "
                   "config.toml); give --force to overwrite it, or another folder")
    assert (out / "result.json").read_text() == first  # untouched
    assert main(["up", str(cfg), "--in-process", "--out", str(out), "--force"]) == 0


@pytest.mark.parametrize("endpoint", ["tcp/0.0.0.0:7447", "tcp/10.1.2.3:7447",
                                      "tcp/[::]:7447", "tcp/example.org:7447"])
def test_listen_beyond_loopback_needs_secure_or_insecure(endpoint, tmp_path, capsys):
    cfg = tmp_path / "good.toml"
    cfg.write_text(GOOD)
    rc = main(["up", str(cfg), "--listen", endpoint, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert err.startswith(f"swarm: error: --listen: {endpoint} is reachable from other hosts")
    assert not (tmp_path / "o").exists()


def test_loopback_listen_is_fine():
    from swarm.runner.options import is_loopback
    assert is_loopback("tcp/127.0.0.1:7447") and is_loopback("tcp/127.3.2.1:1")
    assert is_loopback("tcp/[::1]:7447") and is_loopback("tcp/localhost:7447")
    assert not is_loopback("tcp/0.0.0.0:7447") and not is_loopback("tls/192.168.1.2:7447")


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("swarm: error: "), err
    return lines[0]


def test_a_config_that_is_not_utf8_is_one_line(tmp_path, capsys):
    cfg = tmp_path / "latin.toml"
    cfg.write_bytes(GOOD.encode().replace(b"[world]", b"# caf\xe9\n[world]"))
    rc = main(["up", str(cfg), "--in-process", "--out", str(tmp_path / "out")])
    line = one_error_line(capsys.readouterr().err)
    assert rc == 2 and line.startswith(f"swarm: error: {cfg}: not UTF-8 text"), line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("out", "expected"), [
    ("afile", "is not a folder"),
    ("afile/sub", "is under"),
])
def test_an_out_that_cannot_be_a_folder_is_one_line(out, expected, tmp_path, capsys):
    (tmp_path / "afile").write_text("mine")
    rc = main(["up", str(CONFIGS / "exp7.toml"), "--in-process", "--out", str(tmp_path / out)])
    line = one_error_line(capsys.readouterr().err)
    assert rc == 2 and line.startswith("swarm: error: --out: ") and expected in line, line
    assert (tmp_path / "afile").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


@pytest.mark.integration
@pytest.mark.parametrize("flags", [
    ["--listen", "tcp/127.0.0.1:99999"],
    ["--listen", "garbage", "--insecure"],
    ["--connect", "tcp/127.0.0.1:1"],
    ["--listen", "tcp/127.0.0.1:{busy}"],
    ["--listen", "tcp/127.0.0.1:{busy}", "--local-transport", "unix"],
], ids=["bad-port", "no-endpoint", "nobody-there", "port-taken", "port-taken-unix"])
def test_a_bus_that_cannot_open_is_one_line_and_leaves_no_folder(flags, tmp_path):
    import os
    import socket
    tmp = tmp_path / "tmp"  # the run's temporary folders (a Unix socket's, pymp-*)
    tmp.mkdir()
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        flags = [f.format(busy=busy.getsockname()[1]) for f in flags]
        proc = subprocess.run([sys.executable, "-m", "swarm.cli", "up", str(CONFIGS / "exp7.toml"),
                               *flags, "--out", str(tmp_path / "runs" / "x")],
                              capture_output=True, text=True, timeout=liveness_s(60),
                              env={**os.environ, "TMPDIR": str(tmp)})
    line = one_error_line(proc.stderr)
    assert proc.returncode == 2
    assert line.startswith(f"swarm: error: {flags[0]}: "), line
    assert " at /" not in line  # no Rust source location
    assert not (tmp_path / "runs").exists()
    assert list(tmp.iterdir()) == []


def test_a_failed_run_removes_only_the_folders_it_made_and_only_empty(tmp_path):
    from swarm.runner.distributed import remove_made_folders
    out = tmp_path / "runs" / "a" / "x"
    out.mkdir(parents=True)
    (out / "run.json").write_text("{}")
    (tmp_path / "runs" / "other").mkdir()  # another run's, made since
    remove_made_folders(out, tmp_path / "runs")
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["other"]


def test_force_clears_what_an_earlier_run_left_and_nothing_else(tmp_path):
    """An in-process run with --force onto a distributed run's folder: no pids.json,
    run.json, outcome.json or logs/ of the old run stay beside the new result."""
    out = tmp_path / "run"
    (out / "logs").mkdir(parents=True)
    for name in ("run.json", "pids.json", "outcome.json", "result.json", "logs/world.log"):
        (out / name).write_text("{}")
    (out / "notes.txt").write_text("mine")
    (out / "secrets").mkdir()
    (out / "secrets" / "f1.key").write_text("old")
    (out / "secrets" / "README").write_text("mine")
    assert main(["up", str(CONFIGS / "exp7.toml"), "--in-process", "--no-record", "--force",
                 "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["config.toml", "notes.txt", "result.json",
                                                     "secrets"]
    assert [p.name for p in (out / "secrets").iterdir()] == ["README"]


def test_force_onto_a_folder_that_holds_no_run_removes_nothing(tmp_path):
    """``--out . --force`` in a project of one's own: its logs/ are not a run's."""
    out = tmp_path / "project"
    (out / "logs").mkdir(parents=True)
    (out / "logs" / "build.log").write_text("mine")
    (out / "pids.json").write_text("mine")
    assert main(["up", str(CONFIGS / "exp7.toml"), "--in-process", "--no-record", "--force",
                 "--out", str(out)]) == 0
    assert (out / "logs" / "build.log").read_text() == "mine"
    assert (out / "pids.json").read_text() == "mine"


@pytest.mark.parametrize("extra", [[], ["--secure"], ["--in-process"]])
def test_a_viewer_beyond_loopback_needs_insecure(extra, tmp_path, capsys):
    """``swarm up --secure --foxglove 0.0.0.0:P`` had been accepted without a word and
    served every pose to any client on the network: the viewer has no authentication."""
    cfg = tmp_path / "good.toml"
    cfg.write_text(GOOD)
    rc = main(["up", str(cfg), *extra, "--foxglove", "0.0.0.0:8799", "--out",
               str(tmp_path / "o")])
    line = one_error_line(capsys.readouterr().err)
    assert rc == 2 and line.startswith("swarm: error: --foxglove: 0.0.0.0 is reachable from "
                                       "other hosts, and the Foxglove viewer has no "
                                       "authentication"), line
    assert not (tmp_path / "o").exists()


def test_swarm_view_beyond_loopback_needs_insecure(tmp_path, capsys):
    rc = main(["view", str(tmp_path), "--host", "0.0.0.0"])
    line = one_error_line(capsys.readouterr().err)
    assert rc == 2 and line.startswith("swarm: error: --host: 0.0.0.0 is reachable"), line
    from swarm.runner.options import check_viewer_exposure
    check_viewer_exposure("0.0.0.0", True, "--host")  # --insecure: accepted
    check_viewer_exposure("::1", False, "--host")  # loopback: no flag needed
    # with --insecure the next check is the run folder's, as before
    assert main(["view", str(tmp_path), "--host", "0.0.0.0", "--insecure"]) == 2
    assert "not the folder of a distributed run" in capsys.readouterr().err


def test_swarm_log_serve_beyond_loopback_needs_insecure(capsys):
    """``swarm log serve FILE --host 0.0.0.0`` had served the log's every pose to any
    client on the network, where ``swarm view`` and ``--foxglove`` refuse that host."""
    log = str(CONFIGS.parent / "tests" / "fixtures" / "logs" / "exp7-layout2.mcap")
    rc = main(["log", "serve", log, "--host", "0.0.0.0", "--rate", "0"])
    line = one_error_line(capsys.readouterr().err)
    assert rc == 2 and line.startswith("swarm: error: --host: 0.0.0.0 is reachable from "
                                       "other hosts"), line
    # --insecure accepts the host: the next check (the rate's) is the one that refuses
    assert main(["log", "serve", log, "--host", "0.0.0.0", "--rate", "0", "--insecure"]) == 2
    assert "--rate: must be a number > 0" in capsys.readouterr().err
