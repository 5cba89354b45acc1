"""The secure bus on real zenoh sessions (127.0.0.1, free ports): identities, mTLS, the ACL.

One router (from the ``router.json5`` that :func:`write_configs` wrote) serves
the module; every process opens its session from its own ``<name>.json5``
through :func:`open_checked`. A "reaches nobody" check sends the denied
messages first and an allowed marker last on the same session: zenoh keeps the
order of one session's reliable messages, so once the marker has arrived,
anything sent before it that was let through would have arrived too.
"""

from __future__ import annotations

import json
import stat
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import zenoh
from cryptography import x509
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from swarm.bus import identities
from swarm.bus.identities import make_identities
from swarm.bus.keys import Keys
from swarm.bus.security import (
    CA_FILE,
    ROUTER,
    SecureConnectError,
    open_checked,
    process_config,
    router_config,
    write_configs,
)
from swarm.bus.session import free_tcp_port, publisher
from tests.tiers import liveness_s

RUN = "secure-1-abcdef"
K = Keys(RUN)
ROLES = {"world": "world", "planner": "planner", "recorder": "recorder", "leader": "leader",
         "f1": "follower", "f2": "follower", "j1": "joiner", "p1": "pool"}
#: The pool's robots: f2 has an identity of its own too, f3 none (a pool's only).
POOLS = {"p1": ("f2", "f3")}
#: open_checked's timeout in the failure tests (s); a failure must come before it (+ slack).
FAIL_TIMEOUT_S = 2.0
WAIT_S = 3.0


def wait_for(predicate, timeout_s: float = WAIT_S) -> bool:
    deadline = time.monotonic() + liveness_s(timeout_s)
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return predicate()


@dataclass
class Seen:
    """What a subscriber received: (key, payload) in order, thread-safe enough."""

    items: list[tuple[str, bytes]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def __call__(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.items.append((str(sample.key_expr), sample.payload.to_bytes()))

    def key_list(self) -> list[str]:
        with self.lock:
            return [k for k, _ in self.items]

    def has(self, key: str, data: bytes) -> bool:
        with self.lock:
            return (key, data) in self.items


@dataclass
class Bus:
    secrets: Path
    endpoint: str
    router: zenoh.Session
    sessions: dict[str, zenoh.Session]
    declared: list = field(default_factory=list)

    def keep(self, item):
        self.declared.append(item)
        return item


@pytest.fixture(scope="module")
def bus(tmp_path_factory) -> Iterator[Bus]:
    secrets = tmp_path_factory.mktemp("run") / "secrets"
    make_identities(secrets, list(ROLES))
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    paths = write_configs(secrets, endpoint, ROLES, RUN, POOLS)
    router = zenoh.open(zenoh.Config.from_file(paths[ROUTER]))
    sessions: dict[str, zenoh.Session] = {}
    b = Bus(secrets, endpoint, router, sessions)
    try:
        for name in ("world", "f1", "f2", "j1", "p1"):
            sessions[name] = open_checked(zenoh.Config.from_file(paths[name]), endpoint)
        yield b
    finally:
        for item in reversed(b.declared):
            item.undeclare()
        for s in sessions.values():
            s.close()
        router.close()


# -- identities and files -------------------------------------------------------
def test_identities_files_modes_and_certificates(tmp_path):
    secrets = tmp_path / "secrets"
    ids = make_identities(secrets, ["world", "f1"])
    assert set(ids) == {ROUTER, "world", "f1"}
    assert stat.S_IMODE(secrets.stat().st_mode) == 0o700
    files = sorted(p.name for p in secrets.iterdir())
    assert files == sorted([CA_FILE, "router.key", "router.pem", "world.key", "world.pem",
                            "f1.key", "f1.pem"])  # the CA's key is not among them
    assert all(stat.S_IMODE(p.stat().st_mode) == 0o600 for p in secrets.iterdir())
    ca = x509.load_pem_x509_certificate((secrets / CA_FILE).read_bytes())
    for name, usage in (("f1", ExtendedKeyUsageOID.CLIENT_AUTH),
                        (ROUTER, ExtendedKeyUsageOID.SERVER_AUTH)):
        cert = x509.load_pem_x509_certificate(ids[name].certificate.read_bytes())
        cert.verify_directly_issued_by(ca)
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == name
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert [str(ip) for ip in san.get_values_for_type(x509.IPAddress)] == ["127.0.0.1"]
        assert san.get_values_for_type(x509.DNSName) == ["localhost"]
        assert list(cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value) \
            == [usage]
    paths = write_configs(secrets, "tls/127.0.0.1:7447", {"world": "world", "f1": "follower"},
                          RUN)
    assert set(paths) == {"world", "f1", ROUTER}
    for path in paths.values():
        assert stat.S_IMODE(path.stat().st_mode) == 0o600
        zenoh.Config.from_file(path)  # loadable as JSON5
    assert not [p for p in secrets.iterdir() if p.name.startswith(".")]


def test_a_failure_leaves_nothing_behind(tmp_path, monkeypatch):
    made = []

    def fail_on_second(*args, **kwargs):
        if made:
            raise RuntimeError("disk full")
        made.append(args[0])
        return real(*args, **kwargs)

    real = identities._make_leaf
    monkeypatch.setattr(identities, "_make_leaf", fail_on_second)
    with pytest.raises(RuntimeError, match="disk full"):
        make_identities(tmp_path / "secrets", ["world", "f1"])
    assert list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "x").write_text("")
    with pytest.raises(FileExistsError):
        make_identities(tmp_path / "used", ["f1"])
    with pytest.raises(ValueError, match="reserved"):
        make_identities(tmp_path / "bad", [ROUTER])


def test_spare_identities_are_handed_out_once_each(tmp_path):
    """``swarm join`` takes a spare identity by marking it handed out (atomically: two
    joins at once never get the same), not by trying each until one is free: a joiner
    that squatted every spare robot name had left the next join nothing ("every spare
    joiner identity ... is taken")."""
    from swarm.bus.security import ISSUED_DIR, give_back, hand_out, run_roles, spare_identities
    secrets = tmp_path / "secrets"
    roles = run_roles(["f1", "j2"], joiners=3)  # a follower of the config named j2
    make_identities(secrets, list(roles))
    write_configs(secrets, "tls/127.0.0.1:7447", roles, RUN)
    assert spare_identities(secrets) == ["j1", "j3", "j4"]
    assert [hand_out(secrets) for _ in range(4)] == ["j1", "j3", "j4", None]
    assert stat.S_IMODE((secrets / ISSUED_DIR).stat().st_mode) == 0o700
    assert stat.S_IMODE((secrets / ISSUED_DIR / "j3").stat().st_mode) == 0o600
    give_back(secrets, "j3")
    assert hand_out(secrets) == "j3" and hand_out(secrets, "j3") is None
    assert spare_identities(tmp_path) == []  # no spare list: none


def test_a_join_gives_back_its_own_mark_only(tmp_path):
    """A join whose spawn reply never came gives its identity back; world may have given
    it back first (the robot added, its joiner never announced) and a ``swarm join --id``
    marked it since: that mark stays (removed, that join's spawn had been refused as not
    handed out)."""
    from swarm.bus.security import (
        ISSUED_DIR,
        give_back,
        hand_out,
        mark_returned,
        own_mark,
        run_roles,
    )
    secrets = tmp_path / "secrets"
    roles = run_roles(["f1"], joiners=2)
    make_identities(secrets, list(roles))
    write_configs(secrets, "tls/127.0.0.1:7447", roles, RUN)
    issued = secrets / ISSUED_DIR
    assert hand_out(secrets) == "j1" and own_mark(issued, "j1") is not None
    mark_returned(issued, "j1")  # world gives it back
    (issued / "j1").write_text("999999999 1.000\n")  # a swarm join --id j1, elsewhere
    assert own_mark(issued, "j1") is None
    give_back(secrets, "j1")
    assert (issued / "j1").read_text() == "999999999 1.000\n"
    mark_returned(issued, "j1", b"")  # a plain join's refusal, its claim gone: none goes
    assert (issued / "j1").exists()
    (issued / "j1").unlink()
    assert hand_out(secrets, "j1") == "j1"
    give_back(secrets, "j1")  # its own: gone
    assert not (issued / "j1").exists()


def test_an_identity_world_gave_back_is_handed_out_again_by_name_only(tmp_path):
    """World gives back the identity of a joiner that never announced itself, but its
    robot stays in the run, parked, and a spawn under that identity drives it again. A
    plain ``swarm join`` handed it (in a loaded suite, the slot-theft join of
    test_attacks) had taken over the squatter's robot, its slot unchecked: only
    ``swarm join --id`` takes such an identity now."""
    from swarm.bus.security import ISSUED_DIR, RETURNED_DIR, hand_out, mark_returned, run_roles
    secrets = tmp_path / "secrets"
    roles = run_roles(["f1"], joiners=3)
    make_identities(secrets, list(roles))
    write_configs(secrets, "tls/127.0.0.1:7447", roles, RUN)
    assert hand_out(secrets) == "j1"
    mark_returned(secrets / ISSUED_DIR, "j1")
    assert not (secrets / ISSUED_DIR / "j1").exists()
    assert stat.S_IMODE((secrets / RETURNED_DIR).stat().st_mode) == 0o700
    assert [hand_out(secrets), hand_out(secrets), hand_out(secrets)] == ["j2", "j3", None]
    assert hand_out(secrets, "j1") == "j1"  # by name: it drives its robot again


def test_an_identity_world_gives_back_while_a_plain_join_claims_it_is_not_that_joins(
        tmp_path, monkeypatch):
    """World gives j1 back (returned, then not handed out) after a plain join has looked
    at the returned marks and before it claims j1: the join had got j1, returned mark
    and all, and world would have answered its spawn as the parked robot's rejoin."""
    from swarm.bus import security
    secrets = tmp_path / "secrets"
    roles = security.run_roles(["f1"], joiners=2)
    make_identities(secrets, list(roles))
    write_configs(secrets, "tls/127.0.0.1:7447", roles, RUN)
    assert security.hand_out(secrets) == "j1"  # the squatter's
    claim, real_open, freed = secrets / security.ISSUED_DIR / "j1", security.os.open, []

    def world_frees_j1_first(path: object, flags: int, mode: int = 0o777) -> int:
        if path == claim and not freed:  # the plain join's claim of j1, still marked
            freed.append(True)
            security.mark_returned(claim.parent, "j1")
        return real_open(path, flags, mode)

    monkeypatch.setattr(security.os, "open", world_frees_j1_first)
    assert security.hand_out(secrets) == "j2" and freed
    assert not (secrets / security.ISSUED_DIR / "j1").exists()  # its claim let go


def test_configs_are_clients_behind_a_deny_by_default_router(tmp_path):
    secrets = tmp_path / "s"
    proc = process_config(secrets, "f1", "tls/127.0.0.1:7447")
    assert proc["mode"] == "client" and proc["connect"]["endpoints"] == ["tls/127.0.0.1:7447"]
    assert proc["scouting"]["multicast"]["enabled"] is False
    assert proc["transport"]["link"]["tls"]["enable_mtls"] is True
    router = router_config(secrets, "tls/127.0.0.1:7447", {"f1": "follower"}, RUN)
    acl = router["access_control"]
    assert router["mode"] == "router" and router["transport"]["link"]["tls"]["enable_mtls"]
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert acl["subjects"] == [{"id": "f1", "cert_common_names": ["f1"]}]
    with pytest.raises(ValueError, match="unknown role"):
        router_config(secrets, "tls/127.0.0.1:7447", {"f1": "pilot"}, RUN)


# -- the ACL on a live bus ------------------------------------------------------
@pytest.mark.integration
def test_f1_commands_only_its_own_robot(bus):
    world, f1, f2 = bus.sessions["world"], bus.sessions["f1"], bus.sessions["f2"]
    at_world, at_f2, at_router = Seen(), Seen(), Seen()
    bus.keep(world.declare_subscriber(K.cmd("*"), at_world))
    bus.keep(f2.declare_subscriber(K.clock, at_f2))
    bus.keep(f2.declare_subscriber(K.end, at_f2))
    bus.keep(bus.router.declare_subscriber(K.all, at_router))  # sees all the router lets in
    # Declared publishers, as the nodes have: a client's publisher sends only what a
    # subscription it has been told of matches, so these also check that world and
    # f1 learn of the subscriptions (else even the allowed puts would stay home).
    clock = bus.keep(publisher(world, K.clock))
    end = bus.keep(publisher(world, K.end))
    own = bus.keep(publisher(f1, K.cmd("f1")))
    own_state = bus.keep(publisher(f1, K.state("f1")))  # its snapshots, for the log
    forged = [bus.keep(publisher(f1, key))
              for key in (K.cmd("f2"), K.clock, K.end, K.event("done"), K.rejected("world"),
                          K.state("f2"), K.state("world"))]
    time.sleep(0.2)
    for pub in forged:
        pub.put(b"forged")
    own.put(b"marker")
    own_state.put(b"state")
    assert wait_for(lambda: at_world.has(K.cmd("f1"), b"marker")
                    and at_router.has(K.cmd("f1"), b"marker")
                    and at_router.has(K.state("f1"), b"state"))
    clock.put(b"tick")  # the allowed routes to f2 work: f2 is listening
    end.put(b"end")
    assert wait_for(lambda: at_f2.has(K.clock, b"tick") and at_f2.has(K.end, b"end"))
    time.sleep(0.1)
    assert at_world.key_list() == [K.cmd("f1")]
    # world's tick and end (two publishers: either may come first), not f1's forgeries
    assert at_router.key_list()[:2] == [K.cmd("f1"), K.state("f1")]
    assert sorted(at_router.key_list()[2:]) == sorted([K.clock, K.end])
    assert sorted(at_f2.items) == sorted([(K.clock, b"tick"), (K.end, b"end")])


@pytest.mark.integration
def test_f1_cannot_declare_another_robots_token(bus):
    """The deny-all-let-tokens-through bug (eclipse-zenoh/zenoh#1562) must not be back."""
    world, f1 = bus.sessions["world"], bus.sessions["f1"]
    seen = Seen()
    bus.keep(world.liveliness().declare_subscriber(K.alive_all, seen, history=True))
    time.sleep(0.1)
    bus.keep(f1.liveliness().declare_token(K.alive("follower", "f2")))
    bus.keep(f1.liveliness().declare_token(K.alive("world", "world")))
    bus.keep(f1.liveliness().declare_token(K.alive("follower", "f1")))  # its own: allowed
    assert wait_for(lambda: K.alive("follower", "f1") in seen.key_list())
    time.sleep(0.2)
    assert seen.key_list() == [K.alive("follower", "f1")]
    at_router = [str(r.ok.key_expr)
                 for r in bus.router.liveliness().get(K.alive_all, timeout=liveness_s(1.0))
                 if r.ok is not None]
    assert at_router == [K.alive("follower", "f1")]


@pytest.mark.integration
def test_world_snapshot_answers_a_joiner_only(bus):
    world = bus.sessions["world"]
    bus.keep(world.declare_queryable(K.snapshot, lambda q: q.reply(K.snapshot, b"snap")))
    time.sleep(0.1)

    def ask(name: str, key: str) -> list[bytes]:
        return [r.ok.payload.to_bytes()
                for r in bus.sessions[name].get(key, timeout=liveness_s(1.0))
                if r.ok is not None]

    assert ask("j1", K.snapshot) == [b"snap"]
    assert ask("f1", K.snapshot) == []  # a plain follower may not ask
    # A query wider than the grant is refused whole: a joiner must name its run.
    assert ask("j1", "swarm/*/snapshot") == []


@pytest.mark.integration
def test_a_joiner_may_ask_the_spawn_of_its_own_robot_only(bus):
    """World's queryable is ``spawn/*``; the ACL lets j1 ask ``spawn/j1`` alone, so world,
    which takes the robot from the key, can add no robot but j1's for j1's identity
    (j1's identity once spawned 47 robots under other ids, the id taken from the
    payload). A follower's identity may ask none."""
    world = bus.sessions["world"]
    asked: list[str] = []

    def answer(query: zenoh.Query) -> None:
        asked.append(str(query.key_expr))
        query.reply(query.key_expr, b"yes")

    bus.keep(world.declare_queryable(K.spawn(), answer))
    time.sleep(0.1)

    def ask(name: str, key: str) -> list[bytes]:
        return [r.ok.payload.to_bytes() for r in bus.sessions[name].get(key, timeout=1.0)
                if r.ok is not None]

    assert ask("j1", K.spawn("f2")) == [] and ask("j1", K.spawn("j2")) == []
    assert ask("j1", K.spawn()) == []  # wider than the grant: refused whole
    assert ask("f1", K.spawn("f1")) == []
    assert ask("j1", K.spawn("j1")) == [b"yes"]
    assert asked == [K.spawn("j1")]


@pytest.mark.integration
def test_a_pool_speaks_for_its_robots_only(bus):
    """A pool's identity (``swarm up --secure --robots-per-process K``) may put the
    commands and hold the tokens of its robots, f2 and f3, and its own reports; not
    another robot's command or token, nor world's keys. Tokens and commands of the
    denied kinds are sent first, an allowed marker last (module docstring)."""
    world, pool = bus.sessions["world"], bus.sessions["p1"]
    at_world, at_router, tokens = Seen(), Seen(), Seen()
    bus.keep(world.declare_subscriber(K.cmd("*"), at_world))
    bus.keep(bus.router.declare_subscriber(K.all, at_router))  # all the router lets in
    watch = bus.keep(world.liveliness().declare_subscriber(K.alive_all, tokens, history=True))
    time.sleep(0.2)
    forged = [bus.keep(publisher(pool, key)) for key in (K.cmd("f1"), K.cmd("leader"),
                                                          K.clock, K.rejected("f2"))]
    own = [bus.keep(publisher(pool, key)) for key in (K.cmd("f2"), K.rejected("p1"),
                                                       K.cmd("f3"))]
    # (f1's own token may be up from an earlier test: a robot's that nobody holds)
    declared = [pool.liveliness().declare_token(K.alive(role, r)) for role, r in (
        ("follower", "f4"), ("leader", "leader"), ("follower", "f2"), ("follower", "f3"))]
    try:
        time.sleep(0.2)
        for pub in forged:
            pub.put(b"forged")
        for pub in own:
            pub.put(b"marker")
        assert wait_for(lambda: at_world.has(K.cmd("f3"), b"marker"))
        assert wait_for(lambda: {K.alive("follower", "f2"), K.alive("follower", "f3")}
                        <= set(tokens.key_list()))
        time.sleep(0.2)
        assert at_world.key_list() == [K.cmd("f2"), K.cmd("f3")]
        assert at_router.key_list() == [K.cmd("f2"), K.rejected("p1"), K.cmd("f3")]
        assert {k for k in tokens.key_list() if k.rsplit("/", 1)[-1] in ("f4", "leader")} \
            == set()
    finally:
        for token in declared:
            token.undeclare()
        watch.undeclare()
        bus.declared.remove(watch)


def test_a_pool_identity_needs_its_robots(tmp_path):
    with pytest.raises(ValueError, match="a pool of no robots"):
        router_config(tmp_path, "tls/127.0.0.1:7447", {"p1": "pool"}, RUN)
    acl = router_config(tmp_path, "tls/127.0.0.1:7447", {"p1": "pool"}, RUN,
                        {"p1": ["f1", "f2"]})["access_control"]
    rule = next(r for r in acl["rules"] if r["id"] == "p1:ingress:liveliness_token")
    assert rule["key_exprs"] == [K.alive("follower", "f1"), K.alive("follower", "f2")]


@pytest.mark.integration
def test_zenoh_has_no_limit_of_sessions_per_certificate(bus):
    """What the docs say (docs/security.md, "Not protected"): zenoh 1.10 bounds the
    router's sessions in all (``transport/unicast/max_sessions``, 1,000 by default) and
    matches the ACL per message, not per session, so one identity may open many. The
    router's own session sees each link's certificate name (``auth_identifier``): that
    is what the launcher counts (swarm.runner.sessions). If this fails, zenoh has learnt
    a limit: use it."""
    from swarm.runner.sessions import SESSIONS_PER_IDENTITY, SessionWatch
    watch = SessionWatch(bus.router)
    extra = [open_checked(zenoh.Config.from_file(str(bus.secrets / "j1.json5")),
                          bus.endpoint) for _ in range(5)]
    try:
        names = [link.auth_identifier for link in bus.router.info.links()]
        assert names.count("j1") == 6, names  # the module's j1 and five more
        assert wait_for(lambda: watch.peak.get("j1") == 6)
        assert watch.newly_over() == ["j1"] and watch.newly_over() == []
        assert watch.open["world"] == 1 and len(extra) + 1 > SESSIONS_PER_IDENTITY
        for session in extra:
            session.close()
        assert wait_for(lambda: watch.open.get("j1") == 1)  # closed: counted down
    finally:
        for session in extra:
            session.close()
        watch.close()


# -- sessions that must not get in ------------------------------------------------
def _fails_fast(config: zenoh.Config, endpoint: str, reason: str) -> None:
    """open_checked raises within its timeout (run in a thread, so a hang is a failure)."""
    outcome: list[BaseException | zenoh.Session] = []

    def attempt() -> None:
        try:
            outcome.append(open_checked(config, endpoint, timeout_s=FAIL_TIMEOUT_S))
        except BaseException as exc:
            outcome.append(exc)

    start = time.monotonic()
    worker = threading.Thread(target=attempt, daemon=True)
    worker.start()
    worker.join(FAIL_TIMEOUT_S + 0.5)
    assert outcome, f"open_checked did not return within {FAIL_TIMEOUT_S + 0.5} s"
    if isinstance(outcome[0], zenoh.Session):
        outcome[0].close()
        pytest.fail(f"a session got in through {endpoint}")
    assert time.monotonic() - start < FAIL_TIMEOUT_S + 0.5
    assert isinstance(outcome[0], SecureConnectError), repr(outcome[0])
    message = str(outcome[0])
    assert reason in message and endpoint in message and "\n" not in message


@pytest.mark.integration
def test_plain_tcp_to_the_tls_router_fails(bus):
    tcp = bus.endpoint.replace("tls/", "tcp/")
    conf = zenoh.Config.from_json5(json.dumps(
        {"mode": "client", "connect": {"endpoints": [tcp]},
         "scouting": {"multicast": {"enabled": False}}}))
    _fails_fast(conf, tcp, "tls/ only")


@pytest.mark.integration
def test_tls_without_a_client_certificate_fails(bus):
    conf = process_config(bus.secrets, "f1", bus.endpoint)
    tls = conf["transport"]["link"]["tls"]
    del tls["connect_private_key"], tls["connect_certificate"]
    tls["enable_mtls"] = False
    _fails_fast(zenoh.Config.from_json5(json.dumps(conf)), bus.endpoint, "no client certificate")


@pytest.mark.integration
def test_a_certificate_of_another_ca_fails_even_where_zenoh_would_retry(bus, tmp_path):
    make_identities(tmp_path / "other", ["f1"])
    conf = zenoh.Config.from_json5(json.dumps(process_config(tmp_path / "other", "f1",
                                                             bus.endpoint)))
    _fails_fast(conf, bus.endpoint, "another CA")
    retrying = zenoh.Config.from_json5(json.dumps(process_config(tmp_path / "other", "f1",
                                                                 bus.endpoint)))
    retrying.insert_json5("connect/timeout_ms", "-1")  # zenoh.open alone would block forever
    retrying.insert_json5("connect/exit_on_failure", "false")
    _fails_fast(retrying, bus.endpoint, "another CA")
    peer = zenoh.Config.from_json5(json.dumps(process_config(tmp_path / "other", "f1",
                                                             bus.endpoint)))
    peer.insert_json5("mode", '"peer"')  # zenoh.open returns, without a router (#2720)
    _fails_fast(peer, bus.endpoint, "another CA")


@pytest.mark.integration
def test_a_process_certificate_cannot_pose_as_the_router(bus):
    """Process certificates are for TLS clients only: a node cannot run a fake router."""
    fake = router_config(bus.secrets, f"tls/127.0.0.1:{free_tcp_port()}", {}, RUN)
    tls = fake["transport"]["link"]["tls"]
    tls["listen_private_key"] = str(bus.secrets / "f2.key")
    tls["listen_certificate"] = str(bus.secrets / "f2.pem")
    endpoint = fake["listen"]["endpoints"][0]
    with zenoh.open(zenoh.Config.from_json5(json.dumps(fake))):
        conf = zenoh.Config.from_json5(json.dumps(process_config(bus.secrets, "f1", endpoint)))
        _fails_fast(conf, endpoint, "TLS handshake failed")


def test_force_onto_an_earlier_secure_run_clears_its_identity_marks(tmp_path):
    """``--force`` onto an earlier --secure run: its marks go (issued/ and returned/), so
    the new run's ``swarm join`` hands out j1 first again, and the secrets folder goes
    once emptied; a file of someone else's stays, and so does its folder."""
    from swarm.bus.security import ISSUED_DIR, RETURNED_DIR
    from swarm.runner.options import clear_earlier_run
    run = tmp_path / "run"
    for folder, name in ((ISSUED_DIR, "j2"), (RETURNED_DIR, "j1")):
        (run / "secrets" / folder).mkdir(parents=True)
        (run / "secrets" / folder / name).write_text("")
    (run / "result.json").write_text("{}")
    clear_earlier_run(run)
    assert not (run / "secrets").exists()
    (run / "secrets" / RETURNED_DIR).mkdir(parents=True)
    (run / "secrets" / RETURNED_DIR / "j1").write_text("")
    (run / "secrets" / "notes.txt").write_text("mine")
    (run / "result.json").write_text("{}")
    clear_earlier_run(run)
    assert sorted(p.name for p in (run / "secrets").iterdir()) == ["notes.txt"]
