"""A node started before its router waits for it (the containers of a compose file
start in any order), and one whose router never comes fails with one line at the
deadline; a handshake that can never succeed still fails at once
(``tests/unit/test_security.py``). ``swarm.bus.security.open_checked``,
``swarm node --router-wait``. A controller whose world never comes (world died at
start, where no launcher watches) gives up at ``--world-wait``."""

from __future__ import annotations

import contextlib
import socket
import threading
import time

import zenoh

from swarm.bus.identities import make_identities
from swarm.bus.security import ROUTER, SecureConnectError, open_checked, write_configs
from swarm.bus.session import ReservedPort, make_config
from tests.conftest import CONFIGS
from tests.integration.helpers import run_swarm
from tests.tiers import liveness_s

RUN = "wait-1-abcdef"


def _open_in_a_thread(config: zenoh.Config, endpoint: str, timeout_s: float):
    """open_checked on a thread: (the thread, its outcome list, an event set when it
    starts waiting for the router)."""
    outcome: list[BaseException | zenoh.Session] = []
    waiting = threading.Event()

    def attempt() -> None:
        try:
            outcome.append(open_checked(config, endpoint, timeout_s, on_wait=waiting.set))
        except BaseException as exc:
            outcome.append(exc)

    worker = threading.Thread(target=attempt, daemon=True)
    worker.start()
    return worker, outcome, waiting


def _gets_in_once_the_router_is_up(config: zenoh.Config, endpoint: str,
                                   router_config: zenoh.Config) -> None:
    worker, outcome, waiting = _open_in_a_thread(config, endpoint, liveness_s(30))
    assert waiting.wait(liveness_s(10)), f"open_checked never waited: {outcome}"
    assert not outcome, outcome  # still waiting: nothing listens yet
    router = zenoh.open(router_config)
    try:
        worker.join(liveness_s(30))
        assert outcome, "open_checked did not return after the router came up"
        session = outcome[0]
        assert isinstance(session, zenoh.Session), repr(session)
        assert session.info.routers_zid()
        session.close()
    finally:
        router.close()


def test_a_client_started_before_its_router_gets_in_once_it_is_up():
    with ReservedPort() as port:
        endpoint = port.endpoint()
        _gets_in_once_the_router_is_up(make_config("client", connect=[endpoint]), endpoint,
                                       make_config("router", listen=[endpoint]))


def test_a_secure_node_started_before_its_router_gets_in_once_it_is_up(tmp_path):
    secrets = tmp_path / "secrets"
    roles = {"world": "world", "f1": "follower"}
    make_identities(secrets, list(roles))
    with ReservedPort() as port:
        endpoint = port.endpoint("tls")
        paths = write_configs(secrets, endpoint, roles, RUN)
        _gets_in_once_the_router_is_up(zenoh.Config.from_file(paths["f1"]), endpoint,
                                       zenoh.Config.from_file(paths[ROUTER]))


def test_a_router_that_listens_before_it_handshakes_is_waited_for():
    """Something accepts connections at the endpoint and closes them (a router that
    has just bound its port), then the router proper takes the port: the open waits
    it out (REFUSED_GRACE_S) instead of naming a failed handshake."""
    with ReservedPort() as port:
        endpoint = port.endpoint()
        early = socket.socket()
        early.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        early.bind(("127.0.0.1", port.port))
        early.listen()
        early.settimeout(0.05)
        worker, outcome, _waiting = _open_in_a_thread(
            make_config("client", connect=[endpoint]), endpoint, liveness_s(30))
        refused_until = time.monotonic() + 0.5
        while time.monotonic() < refused_until:
            with contextlib.suppress(TimeoutError):
                early.accept()[0].close()
        early.close()
        router = zenoh.open(make_config("router", listen=[endpoint]))
        try:
            worker.join(liveness_s(30))
            assert outcome and isinstance(outcome[0], zenoh.Session), outcome
            outcome[0].close()
        finally:
            router.close()


def test_a_router_that_never_comes_is_one_line_at_the_deadline():
    with ReservedPort() as port:
        endpoint = port.endpoint()
        start = time.monotonic()
        worker, outcome, waiting = _open_in_a_thread(
            make_config("client", connect=[endpoint]), endpoint, 1.5)
        worker.join(liveness_s(10))
        assert waiting.is_set()
        assert time.monotonic() - start >= 1.0  # it kept trying, not once
        assert outcome and isinstance(outcome[0], SecureConnectError), outcome
        assert str(outcome[0]) == (f"{endpoint}: no router: nothing accepts connections "
                                   f"at 127.0.0.1:{port.port}")


def test_a_node_whose_router_never_comes_says_so_and_exits_2():
    with ReservedPort() as port:
        endpoint = port.endpoint()
        r = run_swarm("node", "follower", str(CONFIGS / "exp7.toml"), "--run", RUN,
                      "--robot", "f1", "--connect", endpoint, "--router-wait", "1",
                      timeout=30)
    assert r.returncode == 2, r.stderr
    assert r.stderr.splitlines() == [
        f"swarm node f1: waiting up to 1 s for a router at {endpoint}",
        f"swarm node follower: error: {endpoint}: no router: nothing accepts connections "
        f"at 127.0.0.1:{port.port}"], r.stderr


def test_a_follower_whose_world_never_comes_gives_up_at_the_deadline():
    with ReservedPort() as port:
        endpoint = port.endpoint()
        router = zenoh.open(make_config("router", listen=[endpoint]))
        try:
            start = time.monotonic()
            r = run_swarm("node", "follower", str(CONFIGS / "exp7.toml"), "--run", RUN,
                          "--robot", "f1", "--connect", endpoint, "--world-wait", "1",
                          timeout=30)
            took = time.monotonic() - start
        finally:
            router.close()
    assert r.returncode == 1, r.stderr
    assert r.stderr.splitlines()[-1] == ("swarm node follower f1: stopped: timed out after "
                                         "1 s waiting for world (its token never came)")
    assert took >= 1.0  # it waited, not gave up at once


def test_a_recorder_whose_world_never_comes_gives_up_and_finishes_its_log(tmp_path):
    from swarm.logs.reader import RunLog

    log = tmp_path / "run.mcap"
    with ReservedPort() as port:
        endpoint = port.endpoint()
        router = zenoh.open(make_config("router", listen=[endpoint]))
        try:
            r = run_swarm("node", "recorder", str(CONFIGS / "exp7.toml"), "--run", RUN,
                          "--connect", endpoint, "--out", str(log), "--world-wait", "1",
                          timeout=30)
        finally:
            router.close()
    assert r.returncode == 1, r.stderr
    assert r.stderr.splitlines()[-1].endswith(
        "stopped: timed out after 1 s waiting for world (its token never came)"), r.stderr
    with RunLog(log) as opened:  # finished: a summary, the run's metadata, no message
        assert opened.indexed and opened.metadata()["swarm"]["run"] == RUN
        assert opened.message_count() == 0
