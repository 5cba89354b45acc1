"""What every node process shares: its session, its hot channel, its clean exit.

Each node reads the one key expression on its critical path (a controller's
``clock``, world's ``cmd/*``) from a zenoh FIFO channel with a blocking
``recv`` in its own loop: no Python callback thread, no extra queue, so a
lockstep round costs what plain zenoh costs. Everything rare (liveliness
changes, a spawn request, the end of the run, a signal) is a :class:`Local`
item on a Python queue of this process; to wake the loop for it, the node
rings a *doorbell*: a put of a random per-process nonce on the hot key with
``Locality.SESSION_LOCAL``, which never leaves the session. What the item says
never travels on the bus, so no other session can stop a node, fake a
liveliness change or inject a spawn: a foreign put on the hot key is only a
payload, decoded and refused like any other bad one.

Every payload from the bus goes through a typed decoder
(:mod:`swarm.bus.messages`); a refused one is dropped and counted
(:class:`~swarm.bus.messages.RejectCounter`), and the node reports its
cumulative counts on ``rejected/<node>`` (at most once a second, and once more
when it closes), so the launcher can put them into ``result.json``.

SIGINT and SIGTERM are blocked in every thread and taken by a small thread
with ``sigwait``; it wakes the loop, which raises :class:`NodeStopped`, and the
session is always closed on the way out (an unclosed session can keep a
process alive).
"""

from __future__ import annotations

import ctypes
import json
import os
import queue
import secrets
import signal
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import zenoh

from swarm.bus.codec import encode
from swarm.bus.keys import Keys
from swarm.bus.messages import RejectCounter, Rejected
from swarm.bus.security import open_checked
from swarm.bus.session import (
    LOW_LATENCY,
    make_config,
    open_session,
    with_shared_memory_setting,
)

#: How long a node waits for the others to appear before it gives up (s).
STARTUP_TIMEOUT_S = 60.0
#: How long a node of ``--connect`` (a client) or ``--zenoh-config`` waits for a router
#: that is not up yet before it fails with one line (s; ``swarm node --router-wait``).
ROUTER_WAIT_S = 30.0
#: How long closing the session may take before the process exits regardless (s).
CLOSE_DEADLINE_S = 2.0
#: How long a node asked to stop waits for its own loop to end once its parent is gone
#: (the launcher killed, the parent-death signal received) before it exits anyway:
#: a loop that hangs (a fault, or a real one) must not keep an orphan alive. The
#: recorder finishes its file well within it; one cut short loses at most its last
#: chunk and summary (``swarm log recover``).
ORPHAN_GRACE_S = 3.0
#: At most one rejection report per key kind and source this often (wall s).
REJECT_REPORT_S = 1.0
_SIGNALS = {signal.SIGINT, signal.SIGTERM}


class NodeStopped(Exception):
    """The loop must end: ``ok`` for a signal or the end of the run, else a failure."""

    def __init__(self, reason: str, ok: bool = False) -> None:
        super().__init__(reason)
        self.ok = ok


#: In the nodes' forkserver and every node forked from it: the forkserver's pid, the
#: parent such a node must not outlive (set by :mod:`swarm.nodes.forkserver_guard`).
forkserver_pid: int | None = None


def exit_with_parent(parent: int | None = None) -> None:
    """Linux: get SIGTERM when the parent process dies, so no orphan survives it.

    The signal is asked for only now: a parent that died before is caught by its pid,
    ``parent`` (the parent this process was started by), which is no longer
    ``getppid()`` once the process has been adopted, by init or by a subreaper (a
    service manager, a container's init); without ``parent``, only an adoption by
    init (pid 1) is seen. Raises :class:`NodeStopped` then."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        return
    if os.getppid() != parent if parent is not None else os.getppid() == 1:
        raise NodeStopped("launcher is gone")


def block_signals() -> None:
    """Block SIGINT/SIGTERM in this thread and every thread started after it.

    Call it first thing in a node process, before zenoh or numpy (OpenBLAS)
    start threads: a signal the kernel hands to a thread that does not block it
    takes its default action and kills the process mid-write.
    """
    signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)


class Inbound:
    """One payload from the hot channel: its key and raw bytes (not yet trusted).

    The key is made a string only when asked for: a controller, which listens to one
    key, never asks, and in a process of a 128-follower swarm (its caches emptied by
    the others since its last tick) making the string costs 18 µs a tick.
    """

    __slots__ = ("_key", "data")

    def __init__(self, key: str | zenoh.KeyExpr, data: bytes) -> None:
        self._key = key
        self.data = data

    @property
    def key(self) -> str:
        """The key the payload came on."""
        key = self._key
        if type(key) is not str:
            key = self._key = str(key)
        return key

    def __repr__(self) -> str:
        return f"Inbound(key={self.key!r}, data={self.data!r})"


@dataclass
class Local:
    """A wake-up from this process (``kind``: e.g. ``live``, ``spawn``): never from the bus."""

    kind: str
    body: Any = None


@dataclass
class Node:
    """One node's session, keys, hot channel, local wake-ups and rejection counts."""

    role: str
    robot: str
    keys: Keys
    session: zenoh.Session
    #: its links to the other lockstep peers are low-latency ones: no payload it sends
    #: there may pass ``swarm.bus.session.LOW_LATENCY_MESSAGE_MAX``
    low_latency: bool = False
    #: the run has a recorder: the snapshots this node puts go to it, and it waits for
    #: the recorder's subscription before announcing itself
    #: (``swarm.bus.session.wait_for_subscriber``)
    recorded: bool = False
    #: how long a node waits for world's token before it gives up (s; ``swarm node
    #: --world-wait``, :meth:`give_up_without_world`)
    world_wait_s: float = STARTUP_TIMEOUT_S
    stop_reason: str | None = None
    sim_t: float = 0.0  # the newest simulated time this node knows (s), for its reports
    _stop_ok: bool = False
    _hot: Any = None
    _hot_key: str = ""
    _declared: list[Any] = field(default_factory=list)
    _timers: list[threading.Timer] = field(default_factory=list)
    _local: queue.SimpleQueue[Local] = field(default_factory=queue.SimpleQueue)
    _doorbell: bytes = field(default_factory=lambda: secrets.token_bytes(16))
    rejects: RejectCounter = field(init=False)

    def __post_init__(self) -> None:
        self.rejects = RejectCounter(self._report_rejections, interval_s=REJECT_REPORT_S)

    @property
    def name(self) -> str:
        """The node's name in reports: its robot, else its role."""
        return self.robot or self.role

    @classmethod
    def open(cls, role: str, robot: str, run: str, mode: str, connect: list[str],
             listen: list[str], zenoh_config: str | None = None,
             low_latency: bool = False, router_wait_s: float = ROUTER_WAIT_S) -> Node:
        """Open the session (after blocking signals) and start the signal thread.

        With ``zenoh_config`` (a JSON5 file, e.g. ``RUN_DIR/secrets/f1.json5``) the
        session is that config's. That one, and a client of ``connect``, waits up to
        ``router_wait_s`` for a router to accept it (a router not up yet: containers
        start in any order), then fails with
        :class:`~swarm.bus.security.SecureConnectError` (:func:`open_checked`).
        """
        block_signals()
        if zenoh_config is not None:
            conf = with_shared_memory_setting(zenoh.Config.from_file(zenoh_config))
            endpoints = json.loads(conf.get_json("connect/endpoints")) or ["(none)"]
        elif mode == "client" and connect:
            conf = make_config(mode, listen=listen, connect=connect,
                               low_latency=low_latency)
            endpoints = list(connect)
        else:
            conf = None
        if conf is not None:
            name = robot or role
            session = open_checked(
                conf, str(endpoints[0]), router_wait_s,
                on_wait=lambda: print(f"swarm node {name}: waiting up to "
                                      f"{router_wait_s:g} s for a router at "
                                      f"{endpoints[0]}", file=sys.stderr, flush=True))
        else:
            session = open_session(mode, listen=listen, connect=connect,
                                   low_latency=low_latency)
        node = cls(role, robot, Keys(run), session,
                   low_latency and LOW_LATENCY and zenoh_config is None)
        threading.Thread(target=node._wait_for_signal, name="signals", daemon=True).start()
        return node

    def _wait_for_signal(self) -> None:
        parent = os.getppid()
        signum = signal.sigwait(_SIGNALS)
        self.stop(f"signal {signal.Signals(signum).name}", ok=True)
        # no more waiting on a second signal, or once the parent is gone (nobody is
        # left to send one: a loop that hangs would make this process an orphan) and
        # the loop has had ORPHAN_GRACE_S to end
        while signal.sigtimedwait(_SIGNALS, ORPHAN_GRACE_S) is None and \
                os.getppid() == parent:
            pass
        os._exit(128 + signum)

    # -- the hot channel -----------------------------------------------------
    def listen_hot(self, key: str) -> None:
        """Declare the subscriber whose FIFO channel the node's loop reads."""
        self._hot_key = key
        self._hot = self.channel(key)

    def wake(self, item: Local | None = None) -> None:
        """Queue ``item`` (if any) and ring the doorbell (from any thread)."""
        if item is not None:
            self._local.put(item)
        if self._hot is None:
            return
        try:
            self.session.put(self._hot_key.replace("*", "_local"), self._doorbell,
                             allowed_destination=zenoh.Locality.SESSION_LOCAL)
        except zenoh.ZError:
            return  # the session is closing: nobody is left to wake

    def stop(self, reason: str, ok: bool = False) -> None:
        """Ask the loop to end (from any thread); ``ok`` when that is no failure."""
        if self.stop_reason is None:
            self.stop_reason, self._stop_ok = reason, ok
        self.wake()

    @property
    def stop_ok(self) -> bool:
        """Whether the stop asked for (:attr:`stop_reason`) is no failure."""
        return self._stop_ok

    def stop_after(self, seconds: float, reason: str, ok: bool = False) -> threading.Timer:
        """:meth:`stop` in ``seconds`` (wall), unless the returned timer is cancelled."""
        timer = threading.Timer(seconds, self.stop, args=(reason, ok))
        timer.daemon = True
        timer.start()
        self._timers.append(timer)
        return timer

    def recv(self) -> Inbound | Local:
        """The next local wake-up or hot-channel payload; raises NodeStopped when asked
        to stop."""
        while True:
            if self.stop_reason is not None:
                raise NodeStopped(self.stop_reason, self._stop_ok)
            if not self._local.empty():  # (wake() queues, then rings: nothing is missed)
                return self._local.get_nowait()
            sample = self._hot.recv()
            data = sample.payload.to_bytes()
            if data != self._doorbell:
                return Inbound(sample.key_expr, data)

    def pending_hot(self) -> list[Inbound]:
        """The hot channel's payloads that are in already, without waiting (doorbells
        left out): what a node reads last, once it has stopped waiting."""
        out: list[Inbound] = []
        while self._hot is not None and (sample := self._hot.try_recv()) is not None:
            data = sample.payload.to_bytes()
            if data != self._doorbell:
                out.append(Inbound(sample.key_expr, data))
        return out

    # -- rejections ----------------------------------------------------------
    def reject(self, exc: Rejected) -> None:
        """Count a refused payload (its report goes out rate-limited)."""
        self.rejects.count(exc)

    def _report_rejections(self, _key: str, _source: str, _n: int, exc: Rejected) -> None:
        self._publish_rejections(str(exc))
        print(f"swarm node {self.name}: rejected {exc}", file=sys.stderr, flush=True)

    def rejected_totals(self) -> dict[str, int]:
        """Payloads refused so far, per key kind."""
        totals: dict[str, int] = {}
        for (key, _src), n in dict(self.rejects.totals).items():
            totals[key] = totals.get(key, 0) + n
        return totals

    def _publish_rejections(self, reason: str) -> None:
        """Put the cumulative counts per key kind on ``rejected/<node>``."""
        totals = self.rejected_totals()
        try:
            self.session.put(self.keys.rejected(self.name),
                             encode({"t": self.sim_t, "node": self.name, "totals": totals,
                                     "reason": reason}))
        except zenoh.ZError:
            return

    # -- the rare paths ------------------------------------------------------
    def on_liveliness(self, key: str, callback: Callable[[str, bool], None]) -> None:
        """Call ``callback(token_key, alive)`` for tokens under ``key`` (current ones too)."""
        def on_token(sample: zenoh.Sample) -> None:
            callback(str(sample.key_expr), sample.kind != zenoh.SampleKind.DELETE)
        self._declared.append(
            self.session.liveliness().declare_subscriber(key, on_token, history=True))

    def give_up_without_world(self, seen: Callable[[], bool] | None = None) -> None:
        """Stop (exit 1) if world's token has not come :attr:`world_wait_s` from now: a
        world that died at start, where no launcher ends the run (compose). The
        controllers and the recorder call it as they begin to wait (the planner, whose
        ACL does not let it watch world's token, does not). ``seen``: whether world's
        token has come, from a watch of it the caller has already (else one of its own).
        """
        if seen is None:
            came = threading.Event()
            seen = came.is_set

            def on_world(_key: str, alive: bool) -> None:
                if alive:
                    came.set()

            self.on_liveliness(self.keys.alive("world", "*"), on_world)

        def no_world() -> None:
            if not seen():
                self.stop(f"timed out after {self.world_wait_s:g} s waiting for world "
                          "(its token never came)", ok=False)

        timer = threading.Timer(self.world_wait_s, no_world)
        timer.daemon = True
        timer.start()
        self._timers.append(timer)

    def on_message(self, key: str, callback: Callable[[str, bytes], None]) -> None:
        """Call ``callback(key, payload bytes)`` from zenoh's thread; it must not block,
        and it decodes (and :meth:`reject`-s) the payload itself. (zenoh-python runs
        each subscriber's callback on a Python thread of its own: two subscribers'
        messages may come out of the order they came in.)"""
        def on_sample(sample: zenoh.Sample) -> None:
            callback(str(sample.key_expr), sample.payload.to_bytes())
        self._declared.append(self.session.declare_subscriber(key, on_sample))

    def queryable(self, key: str, callback: Any) -> None:
        """Answer queries on ``key`` from zenoh's thread (undeclared on close)."""
        self._declared.append(self.session.declare_queryable(key, callback))

    def channel(self, key: str) -> Any:
        """A subscriber whose FIFO channel the caller reads itself (undeclared on close)."""
        sub = self.session.declare_subscriber(key)
        self._declared.append(sub)
        return sub

    def ring(self, key: str, capacity: int) -> Any:
        """A subscriber whose ring channel keeps the newest ``capacity`` samples (older
        ones are overwritten, never waited for); the caller polls it (undeclared on close)."""
        sub = self.session.declare_subscriber(key, zenoh.handlers.RingChannel(capacity))
        self._declared.append(sub)
        return sub

    def announce(self) -> None:
        """Declare this node's liveliness token ``alive/<role>/<robot>``."""
        self.announce_as(self.role, self.robot)

    def announce_as(self, role: str, robot: str) -> None:
        """Declare the token ``alive/<role>/<robot>`` from this node's session: a pool
        declares one for each robot it drives, so that world waits for, and parks,
        every robot as it would one of a process of its own."""
        self._declared.append(
            self.session.liveliness().declare_token(self.keys.alive(role, robot)))

    def close(self) -> None:
        """Undeclare everything and close the session, within CLOSE_DEADLINE_S.

        With the router gone, zenoh's close can wait for a peer that never
        answers; past the deadline the process exits anyway (what it had to
        write, it wrote before closing).
        """
        guard = threading.Timer(CLOSE_DEADLINE_S, os._exit, args=(3,))
        guard.daemon = True
        guard.start()
        if self.rejects.totals:
            self._publish_rejections("final count")
        for timer in self._timers:
            timer.cancel()
        for item in reversed(self._declared):
            try:
                item.undeclare()
            except Exception:
                continue
        self._declared.clear()
        self.session.close()
        guard.cancel()  # closed in time: the process goes on (a joiner tries the next)
