"""Bad input to the commands beside ``swarm up``: one line naming the flag or file and
the reason, exit 2, no traceback (``test_config_errors`` has ``swarm up``'s)."""

from __future__ import annotations

import pytest

from swarm.cli import main
from tests.conftest import CONFIGS

JOIN = ["--start", "0,0,0", "--d", "1", "--phi", "0"]


@pytest.mark.parametrize(("run_json", "argv", "expected"), [
    (b"{", ["join", "{run}", *JOIN], "swarm join: error: {run}/run.json: not a run's run.json"),
    (b"{}", ["join", "{run}", *JOIN], "swarm join: error: {run}/run.json: not a run's run.json"),
    (b"\xff", ["join", "{run}", *JOIN], "swarm join: error: {run}/run.json: not a run's run.json"),
    (None, ["join", "/nonexistent/run", *JOIN], "swarm join: error: /nonexistent/run: neither"),
    (None, ["join", "tcp/127.0.0.1:1", "--run", "a/b*", *JOIN], "swarm join: error: --run: "),
    (None, ["join", "tcp/127.0.0.1:1", "--zenoh-config", "{tmp}/none.json5", "--id", "f9",
            *JOIN], "swarm join: error: --zenoh-config: {tmp}/none.json5: "),
    (None, ["join", "tcp/127.0.0.1:1", "--id", "a/b", *JOIN], "swarm join: error: --id: "),
    (None, ["join", "tcp/127.0.0.1:1", "--slot", "auto"], "swarm join: error: --start: required"),
    (b'{"run_id": "r", "endpoint": "tcp/127.0.0.1:1"}', ["join", "{run}", "--hand-out",
                                                       "{tmp}/out"],
     "swarm join: error: --hand-out: {run} is no --secure run's folder"),
    (None, ["node", "follower", str(CONFIGS / "exp7.toml"), "--run", "a/b*", "--robot", "f1"],
     "swarm: error: --run: 'a/b*' is no run id"),
    (None, ["node", "follower", str(CONFIGS / "exp7.toml"), "--run", "r", "--robot", "f1",
            "--router-wait", "0"],
     "swarm: error: --router-wait: must be a positive number of seconds, not 0"),
    (None, ["node", "follower", str(CONFIGS / "exp7.toml"), "--run", "r", "--robot", "f1",
            "--router-wait", "inf"],
     "swarm: error: --router-wait: must be a positive number of seconds, not inf"),
    (None, ["node", "follower", str(CONFIGS / "exp7.toml"), "--run", "r", "--robot", "f1",
            "--world-wait", "-1"],
     "swarm: error: --world-wait: must be a positive number of seconds, not -1"),
    (None, ["router", "-l", "tcp/127.0.0.1:7499", "-e", "garbage"],
     "swarm: error: --listen/--connect: Endpoints must be of the form"),
    (None, ["router", "-c", "{tmp}/none.json5"], "swarm: error: -c: {tmp}/none.json5: "),
    (None, ["secrets", "{tmp}/s", str(CONFIGS / "exp7.toml"), "--run", "a/b*"],
     "swarm: error: --run: 'a/b*' is no run id"),
    (None, ["secrets", "{tmp}/s", str(CONFIGS / "exp7.toml"), "--run", "r", "--host",
            "bad host!"], "swarm: error: --host: 'bad host!' is no host name or address"),
    (None, ["up", str(CONFIGS / "exp7.toml"), "--in-process", "--external", "f2,f9"],
     "swarm: error: --external: 'f9' is no follower of the config (it has: f1, f2, f3, f4)"),
    (None, ["up", str(CONFIGS / "exp7.toml"), "--in-process", "--external", "f2"],
     "swarm: error: --external: a distributed run's flag"),
], ids=["json-torn", "json-empty", "json-bytes", "no-folder", "bad-run", "no-zenoh-config",
        "bad-id", "no-start", "hand-out-plain", "node-bad-run", "node-router-wait-0",
        "node-router-wait-inf", "node-world-wait-negative", "router-bad-endpoint",
        "router-no-config", "secrets-bad-run", "secrets-bad-host", "external-no-follower",
        "external-in-process"])
def test_bad_input_is_one_line_and_exit_2(run_json, argv, expected, tmp_path, capsys):
    run = tmp_path / "run"
    if run_json is not None:
        run.mkdir()
        (run / "run.json").write_bytes(run_json)
    rc = main([a.format(run=run, tmp=tmp_path) for a in argv])
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith(expected.format(run=run, tmp=tmp_path)), err
    assert " at /" not in err  # no Rust source location


@pytest.mark.parametrize(("host", "endpoint"), [
    ("swarm_router", "tls/swarm_router:7447"),  # a compose service name
    ("[::1]", "tls/[::1]:7447"),
    ("::1", "tls/[::1]:7447"),
    ("10.0.0.2", "tls/10.0.0.2:7447"),
])
def test_secrets_takes_a_host_name_or_an_address(host, endpoint, tmp_path):
    out = tmp_path / "secrets"
    assert main(["secrets", str(out), str(CONFIGS / "exp7.toml"), "--run", "r1",
                 "--host", host]) == 0
    assert endpoint in (out / "router.json5").read_text()


@pytest.mark.parametrize("followers", ["10000", "0"])
def test_a_grid_a_run_cannot_hold_is_one_line_and_writes_nothing(followers, tmp_path, capsys):
    out = tmp_path / "grid.toml"
    rc = main(["scenario", "grid", "--followers", followers, "-o", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert err.startswith("swarm: error: --followers: want 1 to 9,999 (one run may have "
                          "10,000 robots, the leader included"), err
    assert not out.exists()


@pytest.mark.parametrize(("command", "module", "function"), [
    (["plot", "-o", "p.png"], "swarm.logs.plot", "plot_run"),
    (["export", "-o", "e.csv"], "swarm.logs.export", "export"),
])
def test_a_garbled_record_in_plot_or_export_names_the_file(command, module, function,
                                                           tmp_path, capsys, monkeypatch):
    """A garbled record can surface as a UnicodeDecodeError, which is a ValueError: the
    one line must still name the log (it had said only the codec's complaint)."""
    import importlib

    def garbled(*_args, **_kwargs):
        raise UnicodeDecodeError("utf-8", b"\xd2", 0, 1, "invalid continuation byte")

    monkeypatch.setattr(importlib.import_module(module), function, garbled)
    log = tmp_path / "run.mcap"
    log.write_bytes(b"\x89MCAP0\r\n")
    assert main(["log", command[0], str(log), *command[1:]]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"swarm: error: {log}: cannot be "
                                                         "read as an MCAP log"), err
