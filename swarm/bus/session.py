"""Zenoh session setup: router, peer or client, multicast scouting off."""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import zenoh

from swarm.bus.codec import largest_tick_bytes

#: Transport lease (ms). A process that exits or is killed closes its TCP link,
#: and its liveliness tokens vanish for the others at once; the lease bounds how
#: long a process that is frozen or cut off by the network is still believed
#: alive (zenoh's default is 10 s). 1 s was too tight: on a 2-core machine
#: running two sweeps side by side, starved processes missed keep-alives and
#: healthy nodes were declared gone.
LEASE_MS = 3000
#: zenoh's shared memory, on by default in zenoh 1.x: a put of ≥ 3 KB is copied
#: into a 16 MB shared pool and every process runs a watchdog thread for it. Off:
#: at 128 followers the clock (≈ 3.7 KB) took that path, and the lockstep ran 12–16 %
#: faster without it (5 alternated pairs, docs/benchmarks.md); the processes reach
#: each other through the router's TCP (or Unix socket) links either way.
SHARED_MEMORY = False
#: zenoh's low-latency transport on the lockstep's direct links (world and the
#: controllers the launcher starts, when a tick's messages fit, see
#: :data:`LOW_LATENCY_MESSAGE_MAX`): the sending thread writes each message to its
#: link itself, where zenoh's default hands it to the link's sending task through a
#: queue (a wake-up of zenoh's tx thread per message: 130 processes share 2 cores).
#: A link is low-latency only when both of its ends ask for it, so a lockstep peer's
#: link to the router (which keeps zenoh's defaults) is not: everything else, the
#: plan and world's ``done`` among it, crosses that. zenoh's QoS (priorities, none
#: used here) cannot go with it and is off on those peers. Measured against the
#: code before (alternated ``swarm up`` runs of the column, no recorder):
#: docs/benchmarks.md.
LOW_LATENCY = True
#: Largest payload swarm sends over a low-latency link (bytes; the key and zenoh's
#: headers, a few hundred bytes at most, fit in the margin). Such a link carries a
#: message in one piece, never fragmented: one of ≈ 50 kB or more broke the link
#: (zenoh 1.10, measured), and every message after it was lost. Of what crosses the
#: direct links in a run, only the clock grows with it (≈ 30 bytes a robot); but a
#: peer that has just linked (a restarted or reconnected controller) may be sent
#: everything world puts until zenoh has its subscriptions, so every message world
#: puts in a tick must fit: ``poses`` and ``cmds``, ≈ 130 bytes a robot, the largest.
#: The launcher asks for these links only when those of every robot the config names
#: fit (about 280 robots with short ids), and world then refuses a hand join that
#: would make them larger (:func:`low_latency_refusal`).
LOW_LATENCY_MESSAGE_MAX = 32_768
#: How often a peer tries again an endpoint it could not reach yet (ms: first, most):
#: a controller is started right after world and links to world's endpoint as soon
#: as world listens. Until then nothing passes between the two: with gossip off the
#: router does not relay between peers (it relays between a peer and its clients),
#: and world, which waits for every controller's token before tick 0, waits for it.
PEER_RETRY_MS = (50, 500)
#: How long a session's open waits for scouting (ms). zenoh's default, 500 ms, made
#: the launcher's router take half a second to open, with no scouting to wait for
#: (multicast is off, and a router or peer links to the endpoints it is given).
SCOUTING_DELAY_MS = 0
#: zenoh's async runtimes in a node's process (``ZENOH_RUNTIME``, zenoh's RON syntax):
#: two worker threads, where zenoh's default is six (app, acc, net, tx and two rx).
#: A controller's traffic is one message in and one out a tick; each hop between
#: zenoh's threads is a wake-up, and 130 processes of six threads each share 2 cores.
#: Measured against the code before (alternated, no recorder): the lockstep ran
#: 5-36 % faster at 16 followers, 8-15 % at 64, and 9 % at 128 with the recorder
#: (docs/benchmarks.md). The sending side (tx) keeps a thread of its own: with
#: every runtime on one thread, a node whose loop hangs stopped sending keep-alives
#: once its channel was full (zenoh's receive task then waits on the only worker),
#: lost its session after the lease, and never drove again (``test_watchdog``, one
#: run in four). The launcher's router keeps zenoh's default: it carries every
#: process's traffic.
NODE_RUNTIME = ("(app: (worker_threads: 1), acc: (handover: app), rx: (handover: app), "
                "net: (handover: app))")
#: Longest Unix socket path, with its terminating NUL (Linux ``sun_path``).
UNIX_PATH_MAX = 108


def make_config(mode: str, listen: Sequence[str] = (), connect: Sequence[str] = (),
                low_latency: bool = False) -> zenoh.Config:
    """A zenoh config: ``mode`` (router, peer or client), the ``listen`` and ``connect``
    endpoints (e.g. ``tcp/127.0.0.1:7447``), multicast scouting off and not waited for
    (:data:`SCOUTING_DELAY_MS`), lease :data:`LEASE_MS`, shared memory :data:`SHARED_MEMORY`;
    ``low_latency``: zenoh's low-latency transport on the links whose other end asks
    for it too (:data:`LOW_LATENCY`; the caller keeps every payload within
    :data:`LOW_LATENCY_MESSAGE_MAX`).

    A peer links to exactly the endpoints given, and listens on exactly those given
    (none by default, not zenoh's ``tcp/[::]:0``): gossip is off, so peers never find
    and link to each other on their own (at 130 processes that full mesh was a
    discovery storm that never reached tick 0). Opening does not wait for an
    endpoint not up yet: that one is tried again every :data:`PEER_RETRY_MS`."""
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/delay", str(SCOUTING_DELAY_MS))
    conf.insert_json5("transport/link/tx/lease", str(LEASE_MS))
    conf.insert_json5("transport/link/tx/keep_alive", "4")
    with_shared_memory_setting(conf)
    if mode == "peer":
        first_ms, most_ms = PEER_RETRY_MS
        conf.insert_json5("scouting/gossip/enabled", "false")
        conf.insert_json5("connect/timeout_ms", "-1")
        conf.insert_json5("connect/retry", json.dumps(
            {"period_init_ms": first_ms, "period_max_ms": most_ms,
             "period_increase_factor": 2}))
    if listen or mode == "peer":  # a peer's own default would be tcp/[::]:0
        conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    if low_latency and LOW_LATENCY:
        conf.insert_json5("transport/unicast/lowlatency", "true")
        conf.insert_json5("transport/unicast/qos/enabled", "false")
    return conf


def low_latency_refusal(ids: Sequence[str]) -> str | None:
    """Why a run on low-latency direct links may not have the robots ``ids``: a message
    world puts in a tick could be larger than such a link carries (None: it may)."""
    size = largest_tick_bytes(ids)
    if size <= LOW_LATENCY_MESSAGE_MAX:
        return None
    return (f"a tick's messages for {len(ids):,} robots could be {size:,} bytes, more "
            f"than this run's low-latency links carry ({LOW_LATENCY_MESSAGE_MAX:,}); "
            "start the run with --topology star for more robots")


def with_shared_memory_setting(conf: zenoh.Config) -> zenoh.Config:
    """``conf`` with zenoh's shared memory set to :data:`SHARED_MEMORY` (also for a
    config read from a file: ``--secure`` secrets made before the setting existed)."""
    conf.insert_json5("transport/shared_memory/enabled", json.dumps(SHARED_MEMORY))
    return conf


def open_session(mode: str, listen: Sequence[str] = (), connect: Sequence[str] = (),
                 low_latency: bool = False) -> zenoh.Session:
    """A zenoh session opened with :func:`make_config`; close it, or use it as a context
    manager."""
    return zenoh.open(make_config(mode, listen, connect, low_latency))


def use_node_runtime() -> None:
    """Run this process's zenoh on two worker threads (:data:`NODE_RUNTIME`), unless
    ``ZENOH_RUNTIME`` says otherwise. Call it in a process that is one node, before
    its first session: zenoh reads the variable once, when it starts its runtimes.
    An empty ``ZENOH_RUNTIME`` counts as unset (zenoh itself would panic on it)."""
    if not os.environ.get("ZENOH_RUNTIME", "").strip():
        os.environ["ZENOH_RUNTIME"] = NODE_RUNTIME


#: Opens one session (listening nowhere), so that zenoh starts its runtimes from
#: ``ZENOH_RUNTIME``.
_RUNTIME_PROBE = ("import zenoh; c = zenoh.Config(); "
                  "c.insert_json5('scouting/multicast/enabled', 'false'); "
                  "c.insert_json5('listen/endpoints', '[]'); zenoh.open(c).close()")
#: How long the probe may take (s); one that takes longer is not waited for.
RUNTIME_PROBE_S = 10.0
#: Where zenoh's runtimes panic on a ``ZENOH_RUNTIME`` they cannot use (its source
#: path, as a git checkout or a crates.io build names it).
_RUNTIME_PANIC = re.compile(r"zenoh-runtime[^/\\\s]*[/\\]src[/\\]")


def zenoh_runtime_refusal() -> str | None:
    """Why the ``ZENOH_RUNTIME`` in the environment cannot be used (None: unset, or
    zenoh reads it), as one line. An empty one is taken as unset (and removed).

    zenoh reads the variable when a process opens its first session and panics on
    one it cannot use, with a Rust backtrace and its runtime poisoned; so a value
    the user set is tried first in a process of its own (only then: ≈ 0.1–0.3 s).
    Only a panic of zenoh's runtimes refuses it: a probe that fails otherwise, or
    takes over RUNTIME_PROBE_S, lets the command go on and report its own error."""
    value = os.environ.get("ZENOH_RUNTIME")
    if value is None:
        return None
    if not value.strip():
        del os.environ["ZENOH_RUNTIME"]
        return None
    try:
        probe = subprocess.run([sys.executable, "-c", _RUNTIME_PROBE], capture_output=True,
                               text=True, errors="replace", timeout=RUNTIME_PROBE_S,
                               env={**os.environ, "RUST_BACKTRACE": "0"})
    except (subprocess.TimeoutExpired, OSError):
        return None
    lines = probe.stderr.splitlines()
    at = next((i for i, line in enumerate(lines) if _RUNTIME_PANIC.search(line)), None)
    if probe.returncode == 0 or at is None:
        return None
    found = re.search(r"code: (.*?), span: Span \{ start: Position \{ line: (\d+), "
                      r"col: (\d+)", probe.stderr)
    if found:
        reason = f"{found.group(1)} at line {found.group(2)}, column {found.group(3)}"
    else:  # the line after "thread ... panicked at <where>:" is the panic's message
        reason = (zenoh_reason(lines[at + 1]) if at + 1 < len(lines) and lines[at + 1].strip()
                  else "zenoh's runtimes panicked")
    return (f"ZENOH_RUNTIME: zenoh cannot use {value[:60]!r}: {reason} (zenoh's RON "
            "syntax, e.g. \"(app: (worker_threads: 2))\"; unset it for zenoh's default)")


def zenoh_reason(exc: BaseException | str) -> str:
    """A zenoh error as one line for a person: its message, without the Rust source
    locations and the JSON5 wrapping zenoh adds (``invalid port value``)."""
    text = str(exc)
    inner = re.search(r'msg: "((?:[^"\\]|\\.)*)"', text)
    if inner:
        text = inner.group(1)
    text = re.sub(r"\s*at /\S+?\.rs:\d+\.?", "", text)
    return " ".join(text.split()).rstrip(".! ") or type(exc).__name__


def unix_socket_endpoint(folder: Path) -> str | None:
    """A ``unixsock-stream`` endpoint in ``folder`` (which should be private to the
    user: a process that can open the socket is on the bus), or None when its path
    is too long for a Unix socket address (108 bytes)."""
    path = folder / "bus.sock"
    if len(os.fsencode(path)) >= UNIX_PATH_MAX:
        return None
    return f"unixsock-stream/{path}"


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A port that was free a moment ago (the OS picks it). Another process may take
    it before it is bound: hold a :class:`ReservedPort` instead where that matters."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        port: int = s.getsockname()[1]
        return port


class ReservedPort:
    """A TCP port on ``host`` that the OS hands to nobody else until :meth:`close`: a
    socket bound to it with ``SO_REUSEADDR`` that never listens. (A process that
    names this very port and sets ``SO_REUSEADDR`` itself can still listen on it, as
    zenoh is meant to; none that asks for any free port, or connects out, gets it.)

    Linux lets a second socket with ``SO_REUSEADDR`` bind a port whose holder does
    not listen, and zenoh's TCP and TLS listeners set it: the zenoh session (in this
    process or in one started later, e.g. world's) listens on the reserved port, while
    the OS gives it to no ``bind(host, 0)`` and to no outgoing connection in between.
    A port from :func:`free_tcp_port` is free only until someone else takes it; on a
    busy machine (tests side by side, 130 processes opening links) one may."""

    def __init__(self, host: str = "127.0.0.1") -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind((host, 0))
        self.host = host
        self.port: int = self._sock.getsockname()[1]

    def endpoint(self, protocol: str = "tcp") -> str:
        """A zenoh endpoint on the port, e.g. ``tcp/127.0.0.1:40123``."""
        return f"{protocol}/{self.host}:{self.port}"

    def close(self) -> None:
        """Give the port back (a listener already on it stays)."""
        self._sock.close()

    def __enter__(self) -> ReservedPort:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    """Lockstep traffic: express (no batching delay), reliable, blocking on congestion."""
    return session.declare_publisher(key, express=True,
                                     congestion_control=zenoh.CongestionControl.BLOCK)


#: How long a controller waits for the recorder's subscription before it announces
#: itself (s; the recorder is up by then in all but a broken run, where it goes on).
SUBSCRIBER_WAIT_S = 10.0


def wait_for_subscriber(pub: zenoh.Publisher, timeout_s: float = SUBSCRIBER_WAIT_S) -> bool:
    """Wait until ``pub`` has a matching subscriber (zenoh's matching status), for
    ``timeout_s`` at most; whether it has one. A put before the recorder's subscription
    has reached this session is dropped: a fork's controller, whose first snapshot is
    put at its first clock, lost it so (a loaded machine: world's clock came over the
    direct link before the router had told the controller of the recorder)."""
    deadline = time.monotonic() + timeout_s
    while not _matching(pub):
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.005)
    return True


def _matching(pub: zenoh.Publisher) -> bool:
    """``pub``'s matching status (a ``MatchingStatus`` at run time, whose stub says bool)."""
    status: object = pub.matching_status
    return bool(getattr(status, "matching", status))


def burst_publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    """Lockstep traffic put in a burst (a pool's commands, one a robot): reliable and
    blocking as :func:`publisher`'s, but batched, so that zenoh packs the burst into
    few frames; the burst's last message must go out express (:func:`put_express`),
    which sends the batch at once. On a link of zenoh's default transport each express
    message was a frame of its own: at 1,000 followers in pools of 64, world's receiving
    thread spent 13-16 ms a tick on them, 9 ms batched, and the lockstep ran 1.4× faster
    (docs/benchmarks.md). A low-latency link (docs/protocol.md) batches nothing anyway."""
    return session.declare_publisher(key, express=False,
                                     congestion_control=zenoh.CongestionControl.BLOCK)


def put_express(session: zenoh.Session, key: str, payload: bytes) -> None:
    """A put as :func:`publisher`'s, without one: the end of a burst (:func:`burst_publisher`)."""
    session.put(key, payload, express=True, congestion_control=zenoh.CongestionControl.BLOCK)
