"""The launcher's inbox: world's events as zenoh's threads hand them over, bounded.

zenoh's callbacks must not block, and the launcher's loop reads in bursts
(:data:`swarm.runner.distributed.DRAIN_MAX` at a time): in between, events wait here.
A flood (anyone can put on ``event/*`` of a plain run) must not grow it without
bound: it holds at most :data:`INBOX_ITEMS` events and :data:`INBOX_BYTES` of
payload, and drops the oldest to take a new one, counting it (:attr:`Inbox.dropped`).
The lockstep does not come through here (the live view reads world's clock from a
ring of one), and neither does the run's outcome (world's ``outcome.json``; a
dropped ``done`` only makes the launcher find it when world has gone).
"""

from __future__ import annotations

import queue
import threading
from collections import deque

#: Most events the inbox holds, and most bytes of their payloads.
INBOX_ITEMS = 10_000
INBOX_BYTES = 32 << 20


class Inbox:
    """A FIFO of (key, payload) between zenoh's threads and the launcher's loop."""

    def __init__(self, max_items: int = INBOX_ITEMS, max_bytes: int = INBOX_BYTES) -> None:
        self.max_items, self.max_bytes = max_items, max_bytes
        self.dropped = 0  # events the inbox let go to take newer ones
        self._items: deque[tuple[str, bytes]] = deque()
        self._bytes = 0
        self._ready = threading.Condition()

    def put(self, key: str, data: bytes) -> None:
        """Add an event (from any thread), dropping the oldest while it is full."""
        with self._ready:
            self._items.append((key, data))
            self._bytes += len(data)
            while len(self._items) > self.max_items or \
                    (self._bytes > self.max_bytes and len(self._items) > 1):
                self._bytes -= len(self._items.popleft()[1])
                self.dropped += 1
            self._ready.notify()

    def get(self, timeout_s: float | None = None) -> tuple[str, bytes]:
        """The oldest event, waiting up to ``timeout_s`` (None: no wait at all); raises
        :class:`queue.Empty` when there is none."""
        with self._ready:
            if not self._items and timeout_s:
                self._ready.wait(timeout_s)
            if not self._items:
                raise queue.Empty
            key, data = self._items.popleft()
            self._bytes -= len(data)
            return key, data

    def __len__(self) -> int:
        return len(self._items)
