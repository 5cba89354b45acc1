"""What every node process shares: its session, inbox, token and clean exit.

Zenoh callbacks run on zenoh's threads; they only put samples into the node's
inbox (a ``queue.Queue``) and the node's own loop does the work. SIGINT and
SIGTERM end the loop through :class:`NodeStopped`, and the session is always
closed on the way out (an unclosed session can keep a process alive).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import queue
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import zenoh

from swarm.bus.codec import CodecError, decode
from swarm.bus.keys import Keys
from swarm.bus.session import open_session

#: How long a node waits for the others to appear before it gives up (s).
STARTUP_TIMEOUT_S = 60.0


class NodeStopped(Exception):
    """The node was asked to stop (signal) or lost what it cannot run without."""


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


def _raise_stop(signum: int, _frame: Any) -> None:
    raise NodeStopped(f"signal {signal.Signals(signum).name}")


@dataclass
class Inbound:
    """One sample from the bus: its key, decoded payload and kind."""

    key: str
    msg: dict[str, Any]
    kind: str = "put"  # "put" | "delete" (liveliness)


@dataclass
class Node:
    role: str
    robot: str
    keys: Keys
    session: zenoh.Session
    inbox: queue.Queue = field(default_factory=queue.Queue)
    _declared: list = field(default_factory=list)

    @classmethod
    def open(cls, role: str, robot: str, run: str, mode: str, connect: list[str],
             listen: list[str]) -> Node:
        signal.signal(signal.SIGINT, _raise_stop)
        signal.signal(signal.SIGTERM, _raise_stop)
        session = open_session(mode, listen=listen, connect=connect)
        return cls(role, robot, Keys(run), session)

    def _enqueue(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if sample.kind == zenoh.SampleKind.DELETE:
            self.inbox.put(Inbound(key, {}, "delete"))
            return
        try:
            msg = decode(sample.payload.to_bytes())
        except CodecError:
            return
        self.inbox.put(Inbound(key, msg))

    def subscribe(self, key: str, callback: Callable[[zenoh.Sample], None] | None = None) -> None:
        self._declared.append(self.session.declare_subscriber(key, callback or self._enqueue))

    def watch_liveliness(self, key: str) -> None:
        """Liveliness PUT/DELETE of ``key`` into the inbox (with current tokens)."""
        def on_token(sample: zenoh.Sample) -> None:
            kind = "delete" if sample.kind == zenoh.SampleKind.DELETE else "put"
            self.inbox.put(Inbound(str(sample.key_expr), {"_live": True}, kind))
        self._declared.append(
            self.session.liveliness().declare_subscriber(key, on_token, history=True))

    def announce(self) -> None:
        """Declare this node's liveliness token ``alive/<role>/<robot>``."""
        self._declared.append(
            self.session.liveliness().declare_token(self.keys.alive(self.role, self.robot)))

    def get(self, timeout: float) -> Inbound | None:
        try:
            return self.inbox.get(timeout=timeout)
        except queue.Empty:
            return None

    def close(self) -> None:
        for item in reversed(self._declared):
            with contextlib.suppress(Exception):
                item.undeclare()
        self._declared.clear()
        self.session.close()


def wait_until(predicate: Callable[[], bool], step: Callable[[float], None],
               timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise NodeStopped(f"timed out after {timeout:.0f} s waiting for {what}")
        step(0.05)
