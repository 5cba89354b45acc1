"""The newest ``rejected/<node>`` report of each reporter, kept for a reader.

A report is cumulative (each supersedes the last), so a reader that falls behind loses
nothing by keeping only the newest of each node: this is what the recorder logs (at
most one a second per node) and what the launcher reads (as it redraws). The raw bytes
are kept, not decoded: only a report that is read is decoded, so a flood costs a dict
store per message (one node's 1 MB reports had grown a run's log by 100 MB/s and the
launcher's inbox from 88 to 674 MB). At most :data:`MAX_REPORTERS` nodes are kept
apart; a report of any further node is dropped and counted (:attr:`dropped`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from swarm.bus.messages import MAX_REJECTED_BYTES

#: Most reporters kept apart (a run's processes are its robots and four roles; joiners
#: come and go): beyond, their reports are dropped and counted.
MAX_REPORTERS = 1024

#: A report as received: its key and its payload.
Raw = tuple[str, bytes]


@dataclass
class LatestReports:
    """Thread-safe: zenoh's threads :meth:`put`, one reader takes. ``every_s``: a node's
    report is handed out at most this often (wall s; 0: whenever asked)."""

    every_s: float = 0.0
    clock: Callable[[], float] = time.monotonic
    dropped: int = 0
    _held: dict[str, Raw] = field(default_factory=dict)
    _last: dict[str, float] = field(default_factory=dict)
    _known: set[str] = field(default_factory=set)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def put(self, node: str, key: str, data: bytes) -> bool:
        """Keep this report of ``node`` in place of the one held; False if it is dropped
        (a payload over the size limit, which the caller counts as refused, or a node
        beyond :data:`MAX_REPORTERS`, counted here)."""
        if len(data) > MAX_REJECTED_BYTES:
            return False
        with self._lock:
            if node not in self._known:
                if len(self._known) >= MAX_REPORTERS:
                    self.dropped += 1
                    return True
                self._known.add(node)
            self._held[node] = (key, data)
        return True

    def take_due(self) -> list[Raw]:
        """The reports held whose node's last one went at least ``every_s`` ago."""
        now = self.clock()
        with self._lock:
            due = [n for n in self._held if now - self._last.get(n, -self.every_s)
                   >= self.every_s]
            for node in due:
                self._last[node] = now
            return [self._held.pop(n) for n in due]

    def take_all(self) -> list[Raw]:
        """Every report held, now (the log ends, the run is over)."""
        with self._lock:
            held, self._held = self._held, {}
        return list(held.values())
