"""Who may say what on a run's bus: a CA per run, mTLS, and the router's ACL.

Every process of a run gets a key and a certificate of its own, signed by a CA
made for this run alone (:mod:`swarm.bus.identities`), common name = the
process name (``world``, ``f1``, ...). The router (the launcher's embedded one)
listens on ``tls/`` only, requires a client certificate of that CA (mTLS) and
matches each connection to an ACL subject by the certificate's common name; the
ACL denies by default and allows each identity exactly the keys of its role
(docs/protocol.md), on both sides of the router: *ingress* is what it may send
or declare, *egress* what the router delivers to it (samples, queries, replies,
liveliness tokens, and which subscriptions exist). A process runs in client
mode behind the router with scouting off: peers that talk to each other
directly would bypass the ACL.

zenoh retries a failing TLS handshake forever and only logs a warning
(eclipse-zenoh/zenoh#2720), so :func:`open_checked` waits until the session
really has a router and otherwise fails with one line.

What zenoh 1.10 does here (measured; tests/unit/test_security.py):

- a client sends its certificate only with ``enable_mtls: true`` on its own
  side too; TLS 1.3 only; P-256 and Ed25519 keys (PKCS#8) both work, P-256
  is used as the most widely supported;
- an ACL key expression must *include* the message's key: a subscription or
  query wider than the grant (``swarm/*/snapshot``, ``alive/**``) is refused
  whole, not narrowed;
- a client's declared publisher sends only what a subscription it was told
  of matches, and the router tells it with the subscriber's own key (the
  recorder's ``<prefix>/**``): without egress ``declare_subscriber`` on
  ``<prefix>/**``, world's clock never leaves world;
- a session that holds a liveliness subscriber answers a liveliness ``get``
  from its own cache, without a ``liveliness_query`` at the router;
- a denied token never reaches anybody (the deny-all hole of
  eclipse-zenoh/zenoh#1562 is closed); undeclaring a denied declaration
  makes the router log an ERROR "Unknown subscriber/token/interest";
- the router's own session (the launcher's) is not behind the ACL: it sees
  whatever the ACL lets into the router.
"""

from __future__ import annotations

import json
import os
import re
import socket
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zenoh

from swarm.bus.keys import Keys
from swarm.bus.session import LEASE_MS, SCOUTING_DELAY_MS, SHARED_MEMORY

#: The router's identity; no process may take this name.
ROUTER = "router"
#: The CA certificate every process and the router trust (the run's only root).
CA_FILE = "ca.pem"
#: Roles an identity can have in :func:`router_config` (a joiner is a follower that
#: may also ask for world's snapshot and a spawn).
ROLES = ("world", "planner", "recorder", "leader", "follower", "joiner", "viewer", "pool")
#: What a pool's robots are: identity name -> the followers it speaks for.
Pools = Mapping[str, Sequence[str]]
#: Spare identities a run makes for followers that join by hand (j1, j2, ...).
JOINERS = 8
#: In a secrets folder: the names of its spare joiner identities (JSON, a list) ...
SPARE_FILE = "joiners.json"
#: ... and the folder holding a mark per spare identity handed out (:func:`hand_out`),
ISSUED_DIR = "issued"
#: ... and the folder holding a mark per identity world gave back (its robot parked, its
#: joiner never announced itself): only ``swarm join --id`` takes one of those again.
RETURNED_DIR = "returned"
#: How often :func:`open_checked` looks for a router (s).
POLL_S = 0.01
#: How often :func:`open_checked` tries again while nothing listens at its endpoint (s).
RETRY_S = 0.25
#: How long :func:`open_checked` goes on trying an endpoint that listens but refuses
#: the handshake (s): a router just started, before it is the refusal's to name.
REFUSED_GRACE_S = 1.0
#: At most this much of :func:`open_checked`'s timeout is kept for telling why (s).
PROBE_S = 0.25
_NAME = re.compile(r"^[A-Za-z0-9_]{1,64}$")


class SecureConnectError(Exception):
    """A session could not reach its router (one line: the endpoint and the likely reason)."""


@dataclass(frozen=True)
class Identity:
    """The files of one process's identity in a secrets folder."""

    name: str
    key: Path
    certificate: Path


def identity(secrets_dir: Path, name: str) -> Identity:
    """Where the key (``<name>.key``) and certificate (``<name>.pem``) of ``name`` are."""
    secrets_dir = Path(secrets_dir).resolve()
    return Identity(name, secrets_dir / f"{name}.key", secrets_dir / f"{name}.pem")


# -- names and private files ----------------------------------------------------
def check_names(names: Sequence[str]) -> None:
    """Refuse (ValueError) a name that is no robot id, the router's, or given twice."""
    for name in names:
        if not _NAME.match(name):
            raise ValueError(f"identity {name!r}: not a robot id (want {_NAME.pattern})")
        if name == ROUTER:
            raise ValueError(f"identity {name!r}: reserved for the router")
    if len(set(names)) != len(names):
        raise ValueError(f"identities: a name appears twice in {list(names)}")


def write_private(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` (mode 0600) via a temporary file and a rename."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o600)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


# -- configs --------------------------------------------------------------------
def _common(mode: str) -> dict[str, Any]:
    """What every secure config shares: the mode, no scouting of any kind (a peer that
    finds another one directly would bypass the router's ACL) and none waited for,
    session.py's lease and shared-memory setting, TLS links only."""
    return {
        "mode": mode,
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False},
                     "delay": SCOUTING_DELAY_MS},
        "transport": {"link": {"protocols": ["tls"],
                               "tx": {"lease": LEASE_MS, "keep_alive": 4}},
                      "shared_memory": {"enabled": SHARED_MEMORY}},
    }


def process_config(secrets_dir: Path, name: str, connect_endpoint: str) -> dict[str, Any]:
    """The zenoh config (as a dict) of process ``name``: a client of the router at
    ``connect_endpoint`` (``tls/host:port``) that shows its own certificate (mTLS) and
    trusts the run's CA, checking the router's name against the endpoint's host."""
    ident = identity(secrets_dir, name)
    conf = _common("client")
    conf["connect"] = {"endpoints": [connect_endpoint]}
    conf["listen"] = {"endpoints": []}
    conf["transport"]["link"]["tls"] = {
        "root_ca_certificate": str(ident.key.parent / CA_FILE),
        "enable_mtls": True,  # a client sends its certificate only with this set
        "connect_private_key": str(ident.key),
        "connect_certificate": str(ident.certificate),
        "verify_name_on_connect": True,
    }
    return conf


def router_config(secrets_dir: Path, listen_endpoint: str, roles: Mapping[str, str],
                  run: str, pools: Pools | None = None) -> dict[str, Any]:
    """The zenoh config (as a dict) of the run's router: it listens on
    ``listen_endpoint`` (``tls/host:port``), requires a client certificate of the run's
    CA, and lets each identity of ``roles`` (name -> one of :data:`ROLES`) do what its
    role does on run ``run``'s keys (a pool's for its robots in ``pools``); everything
    else is denied."""
    ident = identity(secrets_dir, ROUTER)
    conf = _common("router")
    conf["listen"] = {"endpoints": [listen_endpoint]}
    conf["connect"] = {"endpoints": []}
    conf["transport"]["link"]["tls"] = {
        "root_ca_certificate": str(ident.key.parent / CA_FILE),
        "listen_private_key": str(ident.key),
        "listen_certificate": str(ident.certificate),
        "enable_mtls": True,
    }
    conf["access_control"] = access_control(roles, Keys(run), pools)
    return conf


def run_roles(followers: Sequence[str], joiners: int = JOINERS,
              pools: Pools | None = None) -> dict[str, str]:
    """Every identity of a run: its processes (``followers`` of the config and of its
    scheduled joins included, each its own, and the ``pools`` of followers that share a
    process), and ``joiners`` spare joiner identities ``jN``."""
    roles = {"world": "world", "planner": "planner", "recorder": "recorder",
             "viewer": "viewer", "leader": "leader", **dict.fromkeys(followers, "follower"),
             **dict.fromkeys(pools or {}, "pool")}
    spare = [f"j{n}" for n in range(1, 10_000) if f"j{n}" not in roles][:joiners]
    return roles | dict.fromkeys(spare, "joiner")


def write_configs(secrets_dir: Path, endpoint: str, roles: Mapping[str, str],
                  run: str, pools: Pools | None = None) -> dict[str, Path]:
    """Write ``<name>.json5`` for every process of ``roles`` (a client of ``endpoint``)
    and ``router.json5`` (listening on ``endpoint``) into ``secrets_dir``, each mode 0600
    and loadable with ``zenoh.Config.from_file``; returns the paths by name."""
    secrets_dir = Path(secrets_dir)
    written: dict[str, Path] = {}
    confs = {name: process_config(secrets_dir, name, endpoint) for name in roles}
    confs[ROUTER] = router_config(secrets_dir, endpoint, roles, run, pools)
    for name, conf in confs.items():
        path = secrets_dir / f"{name}.json5"
        write_private(path, (json.dumps(conf, indent=2) + "\n").encode())
        written[name] = path
    spare = [name for name, role in roles.items() if role == "joiner"]
    write_private(secrets_dir / SPARE_FILE, (json.dumps(spare) + "\n").encode())
    return written


# -- handing out the spare identities -------------------------------------------
def spare_identities(secrets_dir: Path) -> list[str]:
    """The spare joiner identities of a secrets folder, in the order they are handed out
    (none for one without :data:`SPARE_FILE`)."""
    try:
        names = json.loads((Path(secrets_dir) / SPARE_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    return [n for n in names if isinstance(n, str) and _NAME.match(n)] \
        if isinstance(names, list) else []


def hand_out(secrets_dir: Path, name: str | None = None) -> str | None:
    """Bind a spare identity to the caller: ``name``, or the first one nobody has been
    given; mark it handed out (``issued/<name>``, made atomically: two joins at once
    never get the same one) and return its name, or None when ``name`` (or every one) is
    handed out already. World takes a spawn only from an identity handed out, and gives
    one back when its robot is parked because its joiner never announced itself
    (:func:`mark_returned`). Such an identity is handed out again only by ``name``
    (``swarm join --id``): its robot is still in the run, and a spawn under it drives
    that robot again, wherever the request asked to start (a plain join handed it had
    taken over a squatter's robot and skipped the slot check)."""
    root = Path(secrets_dir)
    issued = root / ISSUED_DIR
    issued.mkdir(mode=0o700, exist_ok=True)
    if name is not None:
        candidates = [name]
    else:
        candidates = [n for n in spare_identities(root) if not is_returned(root, n)]
    for spare in candidates:
        try:
            fd = os.open(issued / spare, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            continue
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{os.getpid()} {time.time():.3f}\n")
        if name is None and is_returned(root, spare):
            # world gave it back between the look above and the claim (mark_returned
            # marks it returned before it unmarks it handed out): not a plain join's
            (issued / spare).unlink(missing_ok=True)
            continue
        return spare
    return None


def is_returned(secrets_dir: Path, name: str) -> bool:
    """Whether world gave ``name`` back (:func:`mark_returned`): only ``--id`` takes it."""
    return (Path(secrets_dir) / RETURNED_DIR / name).exists()


def issued_mark(issued_dir: Path, name: str) -> bytes | None:
    """What ``name``'s handed-out mark says (the claiming process and when,
    :func:`hand_out`), or None if it is not marked."""
    try:
        return (Path(issued_dir) / name).read_bytes()
    except OSError:
        return None


def own_mark(issued_dir: Path, name: str) -> bytes | None:
    """``name``'s handed-out mark if this process made it (:func:`hand_out` writes the
    claiming process's pid first; no other process has that pid while this one runs)."""
    mark = issued_mark(issued_dir, name)
    return mark if mark is not None and \
        mark.split(b" ", 1)[0] == str(os.getpid()).encode() else None


def mark_returned(issued_dir: Path, name: str, mark: bytes | None = None) -> None:
    """World gives ``name`` back (its robot parked, its joiner never announced itself):
    unmark it handed out and mark it returned (``returned/<name>`` beside ``issued``),
    so that only ``swarm join --id <name>`` takes it again (:func:`hand_out`).
    ``mark``: the handed-out mark the robot was added under (:func:`issued_mark`), if
    known (``b""``: none, every mark stays); a mark that says otherwise is a newer
    join's (``--id``, after this one's was given back) and stays: unmarking it had that
    join's spawn refused as not handed out."""
    returned = Path(issued_dir).parent / RETURNED_DIR
    returned.mkdir(mode=0o700, exist_ok=True)
    (returned / name).touch(mode=0o600)
    if mark is None or issued_mark(issued_dir, name) == mark:
        (Path(issued_dir) / name).unlink(missing_ok=True)


def give_back(secrets_dir: Path, name: str) -> None:
    """Unmark ``name`` (:func:`hand_out`): a join that added no robot under it. Only this
    process's own mark (:func:`own_mark`): world may have given the identity back
    meanwhile (the join's robot added, its reply lost) and a ``swarm join --id`` marked
    it since, whose mark this join had removed."""
    issued = Path(secrets_dir) / ISSUED_DIR
    if own_mark(issued, name) is not None:
        (issued / name).unlink(missing_ok=True)


# -- the ACL --------------------------------------------------------------------
#: (flow, message) -> key expressions: what one identity may do.
Grants = dict[tuple[str, str], list[str]]


def role_grants(role: str, name: str, keys: Keys, robots: Sequence[str] = ()) -> Grants:
    """What identity ``name`` in ``role`` may send (``ingress`` at the router) and be
    sent (``egress``), per zenoh ACL message, on ``keys`` (docs/protocol.md); a pool
    speaks for ``robots``, a follower's each, and no other.

    Besides its role's own, every identity is told which subscriptions of the run
    exist (egress ``declare_subscriber`` on ``<prefix>/**``) and where the queryables
    it may ask are: a client that has declared a publisher sends only what some
    subscription it knows of matches, and the router names each with the
    subscriber's own key (the recorder's ``<prefix>/**``); without them, world's
    clock never leaves world. A subscription's key says nothing its payloads do.
    """
    grants = _pool_grants(name, robots, keys) if role == "pool" else \
        _own_grants(role, name, keys)
    grants[("egress", "declare_subscriber")] = [keys.all]
    queries = grants.get(("ingress", "query"), [])
    if queries:  # world's queryable is spawn/*: a joiner may ask spawn/<its id> of it
        grants[("egress", "declare_queryable")] = [keys.spawn() if q == keys.spawn(name)
                                                   else q for q in queries]
    return grants


def _own_grants(role: str, name: str, keys: Keys) -> Grants:
    if role == "world":
        return _world_grants(name, keys)
    if role == "planner":
        return {("ingress", "put"): [keys.path("*"), keys.rejected(name)],
                ("ingress", "declare_subscriber"): [keys.event("*")],
                ("ingress", "declare_queryable"): [keys.plan],
                ("ingress", "reply"): [keys.plan],
                ("ingress", "liveliness_token"): [keys.alive("planner", name)],
                ("egress", "put"): [keys.event("*")],
                ("egress", "query"): [keys.plan]}
    if role == "recorder":
        return {("ingress", "put"): [keys.rejected(name)],
                ("ingress", "declare_subscriber"): [keys.all],
                ("ingress", "liveliness_token"): [keys.alive("recorder", name)],
                **_watch_world(keys),
                ("egress", "put"): [keys.all]}
    if role == "viewer":  # watches, never speaks: what a Foxglove bridge needs
        return {("ingress", "put"): [keys.rejected(name)],
                ("ingress", "query"): [keys.plan],
                ("egress", "reply"): [keys.plan],
                **_watch_world(keys),
                ("ingress", "declare_subscriber"): [keys.clock, keys.path("*"),
                                                    keys.event("*")],
                ("egress", "put"): [keys.clock, keys.path("*"), keys.event("*")]}
    if role in ("leader", "follower", "joiner"):
        return _controller_grants("leader" if role == "leader" else "follower", name, keys,
                                  joiner=role == "joiner")
    raise ValueError(f"identity {name!r}: unknown role {role!r} (want one of {ROLES})")


def _world_grants(name: str, keys: Keys) -> Grants:
    mine = keys.rejected(name)
    return {("ingress", "put"): [keys.clock, keys.poses, keys.cmds, keys.event("*"), keys.end,
                                 keys.view, keys.state("world"), mine],
            ("ingress", "declare_subscriber"): [keys.cmd("*")],
            ("ingress", "declare_queryable"): [keys.snapshot, keys.spawn()],
            ("ingress", "reply"): [keys.snapshot, keys.spawn()],
            ("ingress", "liveliness_token"): [keys.alive("world", name)],
            ("ingress", "declare_liveliness_subscriber"): [keys.alive_all],
            ("ingress", "liveliness_query"): [keys.alive_all],
            ("egress", "put"): [keys.cmd("*")],
            ("egress", "query"): [keys.snapshot, keys.spawn()],
            ("egress", "liveliness_token"): [keys.alive_all]}


def _pool_grants(name: str, robots: Sequence[str], keys: Keys) -> Grants:
    """A pool's: what each of its followers' own identity may (its command, its
    snapshots, its token, the clock and the run's end), for exactly ``robots``, and its
    own reports."""
    if not robots:
        raise ValueError(f"identity {name!r}: a pool of no robots")
    check_names(robots)
    return {("ingress", "put"): [*(keys.cmd(r) for r in robots),
                                 *(keys.state(r) for r in robots), keys.rejected(name)],
            ("ingress", "declare_subscriber"): [keys.clock, keys.end],
            ("ingress", "liveliness_token"): [keys.alive("follower", r) for r in robots],
            **_watch_world(keys),
            ("egress", "put"): [keys.clock, keys.end]}


def _watch_world(keys: Keys) -> Grants:
    """Watching world's token come and go (the tokens there now, then the changes)."""
    return {("ingress", "declare_liveliness_subscriber"): [keys.alive("world", "*")],
            ("ingress", "liveliness_query"): [keys.alive("world", "*")],
            ("egress", "liveliness_token"): [keys.alive("world", "*")]}


def _controller_grants(role: str, robot: str, keys: Keys, joiner: bool) -> Grants:
    grants: Grants = {
        ("ingress", "put"): [keys.cmd(robot), keys.state(robot), keys.rejected(robot)],
        ("ingress", "declare_subscriber"): [keys.clock, keys.end],
        ("ingress", "liveliness_token"): [keys.alive(role, robot)],
        ("ingress", "query"): [keys.plan],
        **_watch_world(keys),
        ("egress", "put"): [keys.clock, keys.end],
        ("egress", "reply"): [keys.plan]}
    if joiner:  # the spawn of its own robot only: world reads the robot from the key
        grants[("ingress", "query")] += [keys.snapshot, keys.spawn(robot)]
        grants[("egress", "reply")] += [keys.snapshot, keys.spawn(robot)]
    return grants


def access_control(roles: Mapping[str, str], keys: Keys, pools: Pools | None = None
                   ) -> dict[str, Any]:
    """The router's ``access_control`` section: deny by default; per identity a subject
    matched by its certificate's common name, and one allow rule per (flow, message);
    a pool's robots are its entry of ``pools``."""
    rules: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for name, role in roles.items():
        check_names([name])
        ids = []
        robots = (pools or {}).get(name, ())
        for (flow, message), key_exprs in role_grants(role, name, keys, robots).items():
            rule_id = f"{name}:{flow}:{message}"
            rules.append({"id": rule_id, "messages": [message], "flows": [flow],
                          "permission": "allow", "key_exprs": key_exprs})
            ids.append(rule_id)
        subjects.append({"id": name, "cert_common_names": [name]})
        policies.append({"id": name, "rules": ids, "subjects": [name]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


# -- opening a session ----------------------------------------------------------
def open_checked(config: zenoh.Config, endpoint: str, timeout_s: float = 5.0,
                 on_wait: Callable[[], None] | None = None) -> zenoh.Session:
    """Open a session with ``config`` and return it once it has a router; else close it
    and raise :class:`SecureConnectError` within ``timeout_s`` (wall s).

    While nothing accepts a TCP connection at ``endpoint`` (tcp/ or tls/; a router
    not up yet: the containers of a compose file start in any order) it is probed
    again every :data:`RETRY_S` until the deadline, ``on_wait`` called once before
    the first wait; zenoh is asked to open only once a probe is accepted (zenoh.open
    itself was seen blocking for tens of seconds there). Something that listens but
    refuses the handshake for :data:`REFUSED_GRACE_S` (a plain router, another CA)
    fails then: waiting longer cannot mend it (a router that has just begun to
    listen may not take a handshake for a moment). A client whose handshake fails
    makes ``zenoh.open`` raise at once, but with a retrying ``connect`` config it
    blocks forever, and a peer's ``open`` returns with no router at all
    (eclipse-zenoh/zenoh#2720). So zenoh's own connect wait is bounded by
    ``timeout_s`` (``connect/timeout_ms`` of ``config`` is lowered to it if it is
    longer or unbounded) and the session must show a router
    (``info.routers_zid()``) before the deadline. ``endpoint`` (the one the config
    connects to) names the failure.
    """
    probe_s = min(PROBE_S, timeout_s / 5)  # kept for the diagnosis at the end
    deadline = time.monotonic() + timeout_s - probe_s
    _bound_connect_wait(config, timeout_s - probe_s)
    refused_since: float | None = None  # when a listening endpoint first refused it
    while True:
        now = time.monotonic()
        # zenoh.open was seen blocking for tens of seconds while a container's network
        # came up (the probes then showed a name lookup hanging 25-40 s); each probe
        # is bounded but for its lookup, so zenoh is asked only once one is accepted.
        if _probeable(endpoint) and not _listening(endpoint, probe_s):
            if on_wait is not None:  # nothing listens: waiting for a router
                on_wait()
                on_wait = None
        else:
            try:
                session = zenoh.open(config)
                break
            except zenoh.ZError:
                # a router that has just begun to listen may not handshake yet
                refused_since = now if refused_since is None else refused_since
                if now - refused_since >= REFUSED_GRACE_S:
                    raise SecureConnectError(_failure(config, endpoint, probe_s)) from None
        if time.monotonic() + RETRY_S >= deadline:
            raise SecureConnectError(_failure(config, endpoint, probe_s)) from None
        time.sleep(RETRY_S)
    while not session.info.routers_zid():
        if time.monotonic() >= deadline:
            session.close()
            raise SecureConnectError(_failure(config, endpoint, probe_s))
        time.sleep(POLL_S)
    return session


def _bound_connect_wait(config: zenoh.Config, timeout_s: float) -> None:
    limit_ms = int(timeout_s * 1000)
    mode = json.loads(config.get_json("mode")) or "peer"
    wait = json.loads(config.get_json("connect/timeout_ms"))
    if isinstance(wait, dict):
        wait = wait.get(mode)
    if wait is None:  # zenoh's defaults: a client tries once, a router or peer forever
        wait = 0 if mode == "client" else -1
    if not isinstance(wait, int) or wait < 0 or wait > limit_ms:
        config.insert_json5("connect/timeout_ms", str(limit_ms))


def _split(endpoint: str) -> tuple[str, str, str, str]:
    """An endpoint's protocol, ``host:port``, host and port (``tls/[::1]:7447#x`` ->
    ``tls``, ``[::1]:7447``, ``::1``, ``7447``)."""
    proto, _, address = endpoint.partition("/")
    address = address.split("#")[0].split("?")[0]
    host, _, port = address.rpartition(":")
    return proto, address, host.strip("[]"), port


def _probeable(endpoint: str) -> bool:
    """Whether ``endpoint`` is one a plain TCP connection can probe (tcp/, tls/)."""
    return _split(endpoint)[0] in ("tcp", "tls")


def _listening(endpoint: str, probe_s: float) -> bool:
    """Whether something accepts a plain TCP connection at ``endpoint`` within
    ``probe_s``."""
    _proto, _address, host, port = _split(endpoint)
    try:
        with socket.create_connection((host, int(port)), timeout=max(probe_s, 0.01)):
            return True
    except (OSError, ValueError):
        return False


def _failure(config: zenoh.Config, endpoint: str, probe_s: float) -> str:
    """One line: where the session could not get to, and the likely reason (a plain
    TCP connection, at most ``probe_s``, tells a dead endpoint from a refused one)."""
    proto, address, host, _port = _split(endpoint)
    if not _listening(endpoint, probe_s):
        return f"{endpoint}: no router: nothing accepts connections at {address}"
    if proto != "tls":
        return (f"{endpoint}: no router: something listens at {address} but the zenoh "
                f"handshake did not complete (a secure router speaks tls/ only)")
    mtls = json.loads(config.get_json("transport/link/tls/enable_mtls"))
    cert = json.loads(config.get_json("transport/link/tls/connect_certificate"))
    if not (mtls and cert):
        return (f"{endpoint}: no router: the TLS handshake failed: this config shows no "
                f"client certificate (set enable_mtls, connect_private_key, "
                f"connect_certificate)")
    return (f"{endpoint}: no router: the TLS handshake failed: a certificate of another "
            f"CA than the router's (either side), an expired one, or a router certificate "
            f"not made for host {host}")


