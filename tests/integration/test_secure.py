"""``swarm up --secure``: per-process identities, mTLS and an ACL, with real processes.

While exp7 runs secure, four foreign sessions try their luck: one without TLS,
one with TLS but no certificate, one with a certificate of another CA, and one
with f1's own credentials that tries to move f2, stop everyone and fake the
result. The first three never connect; the fourth's puts reach nobody. The run
ends converged, its pose stream equal to the in-process run bit for bit, and no
node had anything to refuse (the ACL stopped it before the decoders saw it).
"""

from __future__ import annotations

import json
import stat
import time

import msgpack
import pytest
import zenoh

from swarm.bus.codec import clock_msg, cmd_msg, cmds_msg, encode, end_msg, poses_msg
from swarm.bus.identities import make_identities
from swarm.bus.security import (
    SecureConnectError,
    open_checked,
    process_config,
)
from swarm.logs.compare import lockstep_streams
from swarm.logs.perrobot import per_robot_messages
from swarm.logs.reader import RunLog
from tests.conftest import CONFIGS
from tests.integration.helpers import (
    JOINER_WALL_S,
    assert_poses_equal_in_process,
    config_variant,
    load_result,
    run_swarm,
    start_swarm,
)
from tests.integration.test_resilience import (
    TWO_FOLLOWERS_NEAR,
    assert_in_bar,
    finish,
    wait_for_ticks,
)
from tests.tiers import liveness_s


def config_from(d: dict) -> zenoh.Config:
    return zenoh.Config.from_json5(json.dumps(d))


def plain_config(endpoint: str) -> zenoh.Config:
    return config_from({"mode": "client", "connect": {"endpoints": [endpoint]},
                        "scouting": {"multicast": {"enabled": False}}})


@pytest.fixture(scope="module")
def secure_run(tmp_path_factory):
    """exp7 at --rate 2: 26 s of wall time (scaled by SWARM_TEST_SLOWDOWN) for an attack
    of about 4 on an idle machine. (exp7 near its goal gave it 10 s: a flood of about 3
    outlasted such a run on a loaded machine, test_fuzz_bus.)"""
    base = tmp_path_factory.mktemp("secure")
    cfg = config_variant(base, "exp7", {})
    run_dir = base / "run"
    proc = start_swarm("up", str(cfg), "--secure", "--rate", f"{2 / liveness_s(1.0):g}",
                       "--out", str(run_dir))
    wait_for_ticks(run_dir)
    info = json.loads((run_dir / "run.json").read_text())
    outcome = {"attempts": attack(run_dir, info, base)}
    # what the attack could not do, it could not do to a running swarm
    assert proc.poll() is None, "the run ended before the attack did"
    outcome["code"], outcome["out"] = finish(proc)
    outcome["config"] = cfg
    return run_dir, info, outcome


def attack(run_dir, info, base) -> dict[str, str]:
    """Every way in that must fail; what each attempt ended with."""
    endpoint, prefix = info["endpoint"], f"swarm/{info['run_id']}"
    port = endpoint.rsplit(":", 1)[1]
    attempts = {}
    other = base / "other-ca"
    make_identities(other, ["f1"])
    for name, conf in (
            ("plain tcp", plain_config(f"tcp/127.0.0.1:{port}")),
            ("tls, no certificate", config_from({
                **json.loads(json.dumps(process_config(run_dir / "secrets", "f1", endpoint))),
                "transport": {"link": {"protocols": ["tls"], "tls": {
                    "root_ca_certificate": str(run_dir / "secrets" / "ca.pem")}}}})),
            ("another CA", config_from(process_config(other, "f1", endpoint)))):
        t0 = time.monotonic()
        with pytest.raises(SecureConnectError) as err:
            open_checked(conf, endpoint, timeout_s=3.0)
        attempts[name] = f"{time.monotonic() - t0:.2f} s: {err.value}"
    conf = base / "other-f1.json5"
    conf.write_text(json.dumps(process_config(other, "f1", endpoint)))
    t0 = time.monotonic()
    r = run_swarm("node", "follower", str(CONFIGS / "exp7.toml"), "--run", info["run_id"],
                  "--robot", "f1", "--zenoh-config", str(conf), timeout=30)
    attempts["node with another CA"] = (r.returncode, time.monotonic() - t0, r.stderr)
    # f1's own credentials: it may speak for f1 only
    session = open_checked(zenoh.Config.from_file(str(run_dir / "secrets" / "f1.json5")),
                           endpoint)
    try:
        for k in range(50):
            session.put(f"{prefix}/cmd/f2", cmd_msg(k, k * 0.05, 0.6, 2.0))
            session.put(f"{prefix}/clock", clock_msg(10_000 + k, 500.0, {"f2": (0, 0, 0)}))
        session.put(f"{prefix}/lockstep/end", end_msg(1.0, 20))
        session.put(f"{prefix}/event/done", encode({
            "t": 1.0, "tick": 20, "completed": True, "reason": "converged", "ticks": 20,
            "sim_time_s": 1.0, "poses": {}, "slots": {}, "parked": [], "collisions": [],
            "min_separation_m": 1.0, "min_obstacle_clearance_m": 1.0}))
        session.put(f"{prefix}/pose/f2", b"\xc1")
        session.put(f"{prefix}/poses", poses_msg(20, 1.0, {"f2": (9.0, 9.0, 0.0)}, {}))
        session.put(f"{prefix}/cmds", cmds_msg(20, 1.0, [("f2", cmd_msg(20, 1.0, 0.6, 2.0))]))
        replies = list(session.get(f"{prefix}/spawn/f9", payload=msgpack.packb(
            {"_v": 1, "id": "f9", "start": [0.5, 2.5, 0.0], "d": 3.5, "phi": 0.0}),
            timeout=2.0))
        attempts["f1 asks world to spawn"] = f"{len([r for r in replies if r.ok])} replies"
        token = session.liveliness().declare_token(f"{prefix}/alive/follower/f2")
        time.sleep(0.5)
        token.undeclare()
    finally:
        session.close()
    return attempts


def test_no_credentials_wrong_ca_or_plain_tcp_cannot_connect(secure_run):
    _run_dir, _info, outcome = secure_run
    attempts = outcome["attempts"]
    for name in ("plain tcp", "tls, no certificate", "another CA"):
        seconds = float(attempts[name].split(" s:")[0])
        assert seconds < 3.5, attempts[name]  # a one-line error within seconds
        assert "no router" in attempts[name]
    assert attempts["f1 asks world to spawn"] == "0 replies"


def test_f1s_credentials_move_nobody_stop_nobody_and_fake_nothing(secure_run):
    run_dir, info, outcome = secure_run
    assert outcome["code"] == 0, outcome["out"]
    result = load_result(run_dir)
    assert result["completed"] and result["parked"] == [] and not result["collisions"]
    assert result["sim_time_s"] > 1.0 and result["ticks"] > 20  # not the forged done
    assert result["rejected_total"] == 0  # the ACL stopped it all before any decoder
    for robot in result["robots"]:
        assert_in_bar(robot)
    assert_poses_equal_in_process(run_dir / "run.mcap", outcome["config"], info["run_id"])
    streams = lockstep_streams(run_dir / "run.mcap")  # no forged command in the log
    assert len(streams["cmds"]) == len(streams["clock"]) == result["ticks"] + 1
    with RunLog(run_dir / "run.mcap") as log:
        f2 = [m.msg for m in per_robot_messages(log, "*/cmd/f2")]
    assert [c["tick"] for c in f2] == list(range(result["ticks"] + 1))


def test_no_direct_link_bypasses_the_acl(secure_run):
    """A secure run puts everything through the router, where the ACL is enforced:
    world has no endpoint of its own for direct links."""
    _run_dir, info, _outcome = secure_run
    assert info["secure"] and info["world_link"] is None


def test_the_secrets_are_private_and_loadable(secure_run):
    run_dir, _info, _outcome = secure_run
    secrets = run_dir / "secrets"
    assert stat.S_IMODE(secrets.stat().st_mode) == 0o700
    names = {p.stem for p in secrets.glob("*.json5")}
    assert {"world", "planner", "leader", "f1", "f2", "f3", "f4", "recorder", "router",
            "j1"} <= names
    for path in secrets.iterdir():
        assert stat.S_IMODE(path.stat().st_mode) == 0o600, path
    for name in names:
        zenoh.Config.from_file(str(secrets / f"{name}.json5"))


def test_a_joiner_gets_a_spare_identity_and_converges(tmp_path):
    cfg = tmp_path / "two.toml"
    cfg.write_text(TWO_FOLLOWERS_NEAR.replace('"exp7-two"', '"exp7-sec"'))
    run_dir = tmp_path / "run"
    # the two converge near t = 19 s: kept open JOINER_WALL_S of wall time (at --rate 4)
    # for the join
    proc = start_swarm("up", str(cfg), "--secure", "--rate", "4", "--wait-for-joins",
                       f"{4 * liveness_s(JOINER_WALL_S):g}", "--out", str(run_dir))
    wait_for_ticks(run_dir)
    join = run_swarm("join", str(run_dir), "--start", "0.5,2.5,0", "--slot", "auto")
    code, out = finish(proc)
    assert join.returncode == 0, join.stdout + join.stderr
    assert "joined as j1" in join.stdout
    assert code == 0, out
    j1 = next(r for r in load_result(run_dir)["robots"] if r["id"] == "j1")
    assert_in_bar(j1)


def test_a_node_with_another_cas_config_fails_in_one_line(secure_run):
    _run_dir, _info, outcome = secure_run
    code, seconds, stderr = outcome["attempts"]["node with another CA"]
    assert code == 2 and seconds < 15, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "the TLS handshake failed" in lines[0], stderr
