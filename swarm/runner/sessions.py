"""How many sessions each identity holds on a ``--secure`` run's router; who holds too many.

zenoh 1.10 bounds a router's sessions in all (``transport/unicast/max_sessions``,
1,000 by default), not per certificate, and its ACL judges messages, not sessions:
one identity may open sessions until the router takes no more, after which a
restarted or late process cannot connect (one joiner certificate opened 1,000 in
7 s). Nor can the router's own session close another one's transport: neither
zenoh-python's API nor the router's admin space offers it (1.10.2,
tests/unit/test_security.py). So the launcher cannot stop such a flood; what it
can do is see it: its router session lists every link with the name of the
certificate it came with (``Link.auth_identifier``, the common name), and an
identity that holds more than :data:`SESSIONS_PER_IDENTITY` at once is named in a
``session_flood`` event (docs/security.md, "Not protected").
"""

from __future__ import annotations

import threading
from typing import Any

import zenoh

#: Sessions one identity may hold at once before it is named: a process has one; a
#: restarted one may overlap its predecessor's until the lease ends.
SESSIONS_PER_IDENTITY = 4


class SessionWatch:
    """Counts the links of ``session`` (the run's router) per certificate name."""

    def __init__(self, session: zenoh.Session) -> None:
        self._lock = threading.Lock()
        self.open: dict[str, int] = {}
        self.peak: dict[str, int] = {}  # identities over the limit: the most they held
        self._new: list[str] = []
        self._listener: Any = session.info.declare_link_events_listener(self._on_link,
                                                                        history=True)

    def _on_link(self, event: zenoh.LinkEvent) -> None:
        name = event.link.auth_identifier
        if name is None:
            return  # not a TLS link with a certificate: no identity to count
        with self._lock:
            held = self.open.get(name, 0) + (1 if event.kind == zenoh.SampleKind.PUT else -1)
            self.open[name] = max(held, 0)
            if held > SESSIONS_PER_IDENTITY:
                if name not in self.peak:
                    self._new.append(name)
                self.peak[name] = max(self.peak.get(name, 0), held)

    def newly_over(self) -> list[str]:
        """The identities that went over the limit since the last call."""
        with self._lock:
            new, self._new = self._new, []
        return new

    def close(self) -> None:
        self._listener.undeclare()
