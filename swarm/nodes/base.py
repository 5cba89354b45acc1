"""What every node process shares: its session, its hot channel, its clean exit.

Each node reads the one key expression on its critical path (a controller's
``clock``, world's ``cmd/*``) from a zenoh FIFO channel with a blocking
``recv`` in its own loop: no Python callback thread, no extra queue, so a
lockstep round costs what plain zenoh costs. Everything rare (liveliness
changes, the end of the run, a signal) is turned into a message put on that
same key with ``Locality.SESSION_LOCAL``, which only this session sees, so the
loop wakes for it too.

SIGINT and SIGTERM are blocked in every thread and taken by a small thread
with ``sigwait``; it wakes the loop, which raises :class:`NodeStopped`, and the
session is always closed on the way out (an unclosed session can keep a
process alive).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
from dataclasses import dataclass, field
from typing import Any

import zenoh

from swarm.bus.codec import CodecError, decode, encode
from swarm.bus.keys import Keys
from swarm.bus.session import open_session

#: How long a node waits for the others to appear before it gives up (s).
STARTUP_TIMEOUT_S = 60.0
#: How long closing the session may take before the process exits regardless (s).
CLOSE_DEADLINE_S = 2.0
_SIGNALS = {signal.SIGINT, signal.SIGTERM}


class NodeStopped(Exception):
    """The loop must end: ``ok`` for a signal or the end of the run, else a failure."""

    def __init__(self, reason: str, ok: bool = False) -> None:
        super().__init__(reason)
        self.ok = ok


def exit_with_parent() -> None:
    """Linux: get SIGTERM when the launching process dies, so no orphan survives it."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        return
    if os.getppid() == 1:  # the parent is already gone
        raise NodeStopped("launcher is gone")


def block_signals() -> None:
    """Block SIGINT/SIGTERM in this thread and every thread started after it.

    Call it first thing in a node process, before zenoh or numpy (OpenBLAS)
    start threads: a signal the kernel hands to a thread that does not block it
    takes its default action and kills the process mid-write.
    """
    signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)


@dataclass
class Inbound:
    """One message from the hot channel: its key and decoded payload."""

    key: str
    msg: dict[str, Any]


@dataclass
class Node:
    role: str
    robot: str
    keys: Keys
    session: zenoh.Session
    stop_reason: str | None = None
    _stop_ok: bool = False
    _hot: Any = None
    _hot_key: str = ""
    _declared: list = field(default_factory=list)
    _timers: list = field(default_factory=list)

    @classmethod
    def open(cls, role: str, robot: str, run: str, mode: str, connect: list[str],
             listen: list[str]) -> Node:
        block_signals()
        session = open_session(mode, listen=listen, connect=connect)
        node = cls(role, robot, Keys(run), session)
        threading.Thread(target=node._wait_for_signal, name="signals", daemon=True).start()
        return node

    def _wait_for_signal(self) -> None:
        signum = signal.sigwait(_SIGNALS)
        self.stop(f"signal {signal.Signals(signum).name}", ok=True)
        signal.sigwait(_SIGNALS)  # a second signal: no more waiting
        os._exit(128 + signum)

    # -- the hot channel -----------------------------------------------------
    def listen_hot(self, key: str) -> None:
        """Declare the subscriber whose FIFO channel the node's loop reads."""
        self._hot_key = key
        self._hot = self.channel(key)

    def inject(self, key: str | None, body: dict[str, Any]) -> None:
        """Put ``body`` on the hot channel, seen by this session only."""
        if self._hot is None:
            return
        target = key or self._hot_key.replace("*", "_local")
        try:
            self.session.put(target, encode(body),
                             allowed_destination=zenoh.Locality.SESSION_LOCAL)
        except zenoh.ZError:
            return  # the session is closing: nobody is left to wake

    def stop(self, reason: str, ok: bool = False) -> None:
        """Ask the loop to end (from any thread); ``ok`` when that is no failure."""
        if self.stop_reason is None:
            self.stop_reason, self._stop_ok = reason, ok
        self.inject(None, {"_stop": reason, "_ok": ok})

    def stop_after(self, seconds: float, reason: str, ok: bool = False) -> threading.Timer:
        timer = threading.Timer(seconds, self.stop, args=(reason, ok))
        timer.daemon = True
        timer.start()
        self._timers.append(timer)
        return timer

    def recv(self) -> Inbound:
        """The next message of the hot channel; raises NodeStopped when asked to stop."""
        while True:
            if self.stop_reason is not None:
                raise NodeStopped(self.stop_reason, self._stop_ok)
            sample = self._hot.recv()
            try:
                msg = decode(sample.payload.to_bytes())
            except CodecError:
                continue
            if "_stop" in msg:
                raise NodeStopped(str(msg["_stop"]), bool(msg.get("_ok")))
            return Inbound(str(sample.key_expr), msg)

    # -- the rare paths ------------------------------------------------------
    def on_liveliness(self, key: str, callback: Any) -> None:
        """Call ``callback(token_key, alive)`` for tokens under ``key`` (current ones too)."""
        def on_token(sample: zenoh.Sample) -> None:
            callback(str(sample.key_expr), sample.kind != zenoh.SampleKind.DELETE)
        self._declared.append(
            self.session.liveliness().declare_subscriber(key, on_token, history=True))

    def on_message(self, key: str, callback: Any) -> None:
        """Call ``callback(key, msg)`` from zenoh's thread; it must not block."""
        def on_sample(sample: zenoh.Sample) -> None:
            try:
                callback(str(sample.key_expr), decode(sample.payload.to_bytes()))
            except CodecError:
                return
        self._declared.append(self.session.declare_subscriber(key, on_sample))

    def queryable(self, key: str, callback: Any) -> None:
        """Answer queries on ``key`` from zenoh's thread (undeclared on close)."""
        self._declared.append(self.session.declare_queryable(key, callback))

    def channel(self, key: str) -> Any:
        """A subscriber whose FIFO channel the caller reads itself (undeclared on close)."""
        sub = self.session.declare_subscriber(key)
        self._declared.append(sub)
        return sub

    def announce(self) -> None:
        """Declare this node's liveliness token ``alive/<role>/<robot>``."""
        self._declared.append(
            self.session.liveliness().declare_token(self.keys.alive(self.role, self.robot)))

    def close(self) -> None:
        """Undeclare everything and close the session, within CLOSE_DEADLINE_S.

        With the router gone, zenoh's close can wait for a peer that never
        answers; past the deadline the process exits anyway (what it had to
        write, it wrote before closing).
        """
        guard = threading.Timer(CLOSE_DEADLINE_S, os._exit, args=(3,))
        guard.daemon = True
        guard.start()
        for timer in self._timers:
            timer.cancel()
        for item in reversed(self._declared):
            try:
                item.undeclare()
            except Exception:
                continue
        self._declared.clear()
        self.session.close()
