"""Who may add a robot to a running swarm, how often, and what world says of it.

World answers ``spawn/<robot>`` queries (``swarm join``) from its loop; before the
model's own checks (a free start, a free slot: :meth:`Lockstep.spawn_refusal`) it
asks the :class:`Admission` here (docs/security.md, "Joiners"):

- the robot is the key's: behind the ACL each joiner identity may ask the key of its
  own id only, so an identity adds one robot, its own (a second spawn of it is refused
  by name while the robot is there);
- one robot per session: a request says which session asks (``session``, its zenoh
  id); a session that added a robot is refused another. Requests that say nothing
  share one session. In a plain run this binds honest clients only: anyone who can
  reach the bus can say any session (or drive any robot);
- a world told where the issued identities are (``swarm up --secure``: the run's
  ``secrets/issued``) takes a spawn only from an identity ``swarm join`` has handed
  out, and frees it again (:meth:`Admission.free`) when its robot is parked because
  its joiner never announced itself: marked returned, it is handed out again only by
  name (``swarm join --id``), since a spawn under it drives that robot again;
- each robot key and each session may ask :data:`SPAWN_BURST` times at once, then once
  every :data:`SPAWN_REFILL_S`: a request beyond that is refused unread;
- refusals become events, but of one robot key only the first :data:`EVENTS_FIRST`,
  then one every :data:`EVENTS_EVERY_S` with ``repeated``: how many it stands for
  (5,703 refused requests had made 5,703 events, a 1 MB ``result.json``); past
  :data:`MAX_EVENT_SOURCES` robot keys, the others share one budget.

Every table here is bounded (:data:`MAX_KEYS`): keys beyond it share one entry.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from swarm.bus.security import issued_mark, mark_returned
from swarm.model.joiners import Joiners

#: Spawn requests each robot key and each session may make at once, and how often one
#: more comes back (s of wall time): a person's join asks once.
SPAWN_BURST, SPAWN_REFILL_S = 16, 1.0
#: Refused-spawn events of one robot key put as they come, then at most one this often
#: (s of wall time), each carrying how many refusals it stands for.
EVENTS_FIRST, EVENTS_EVERY_S = 4, 1.0
#: Most keys (robots, sessions) a table keeps apart; the others share the key "*".
MAX_KEYS = 256
#: Most robot keys whose refused events are told apart: a flood under many names shares
#: one budget once past them (a person's joins are refused under a few at most).
MAX_EVENT_SOURCES = 16
#: The session of a request that names none.
ANONYMOUS = "anonymous"


def session_of(session: str) -> str:
    """The source a request counts under: its session, or :data:`ANONYMOUS`."""
    return f"session {session}" if session else ANONYMOUS


@dataclass
class Buckets:
    """A token bucket per key: ``burst`` tokens, one more every ``refill_s``."""

    burst: int
    refill_s: float
    clock: Callable[[], float] = time.monotonic
    _state: dict[str, tuple[float, float]] = field(default_factory=dict)

    def take(self, key: str) -> bool:
        """Take a token of ``key``'s bucket; False when it is empty. A new key when the
        table is full first drops the buckets that have filled up again (one is then as a
        new one): a joiner asking once a second under a new session id each time had
        filled the table for good, and every other join shared the one bucket left."""
        now = self.clock()
        if key not in self._state and len(self._state) >= MAX_KEYS:
            self._state = {k: (tokens, then) for k, (tokens, then) in self._state.items()
                           if tokens + (now - then) / self.refill_s < self.burst}
            if len(self._state) >= MAX_KEYS:
                key = "*"
        tokens, then = self._state.get(key, (float(self.burst), now))
        tokens = min(float(self.burst), tokens + (now - then) / self.refill_s)
        if tokens < 1.0:
            self._state[key] = (tokens, now)
            return False
        self._state[key] = (tokens - 1.0, now)
        return True


@dataclass
class Coalescer:
    """Events of one kind per source: the first ``first`` go out; after that at most one
    every ``every_s``, standing for the ones held back since the last."""

    first: int = EVENTS_FIRST
    every_s: float = EVENTS_EVERY_S
    clock: Callable[[], float] = time.monotonic
    _sent: dict[str, tuple[int, float]] = field(default_factory=dict)
    _held: dict[str, tuple[int, str]] = field(default_factory=dict)

    def offer(self, source: str, reason: str) -> tuple[str, int] | None:
        """One more event of ``source``: (the source it goes out as, how many events it
        stands for), or None when it is held back (counted)."""
        if source not in self._sent and len(self._sent) >= MAX_EVENT_SOURCES:
            source = "*"
        now = self.clock()
        sent, last = self._sent.get(source, (0, -self.every_s))
        held = self._held.pop(source, (0, reason))[0] + 1
        if sent >= self.first and now - last < self.every_s:
            self._held[source] = (held, reason)
            return None
        self._sent[source] = (sent + 1, now)
        return source, held

    def flush(self) -> list[tuple[str, str, int]]:
        """What is held back: (source, its latest reason, how many), and forget it."""
        held, self._held = self._held, {}
        return [(source, reason, n) for source, (n, reason) in held.items()]


@dataclass
class Admission:
    """World's rules for spawn requests (the module docstring); ``issued``: the folder
    of the identities handed out, if world is to check them."""

    issued: Path | None = None
    buckets: Buckets = field(default_factory=lambda: Buckets(SPAWN_BURST, SPAWN_REFILL_S))
    events: Coalescer = field(default_factory=Coalescer)
    #: session -> the robot it added; the robots added by a request
    bound: dict[str, str] = field(default_factory=dict)
    #: the robots added by hand, their stalls and those given up on: world's lockstep's
    #: (its snapshot carries them into a fork)
    joiners: Joiners = field(default_factory=Joiners)
    #: robot -> the handed-out mark its robot was added or driven again under (``issued``)
    marks: dict[str, bytes] = field(default_factory=dict)

    def too_often(self, robot: str, session: str | None = None) -> str | None:
        """Why this request is refused unread (asked too often), if it is."""
        if not self.buckets.take(f"robot {robot}"):
            return (f"too many spawn requests for {robot} (at most {SPAWN_BURST}, then one "
                    f"every {SPAWN_REFILL_S:g} s)")
        if session is not None and not self.buckets.take(session):
            return (f"too many spawn requests from this session (at most {SPAWN_BURST}, "
                    f"then one every {SPAWN_REFILL_S:g} s)")
        return None

    def refusal(self, robot: str, session: str, mark: str = "") -> str | None:
        """Why ``session`` may not add (or drive again) ``robot``, by these rules;
        ``mark``: the handed-out mark the request says it was made under ("": none)."""
        if self.issued is not None:
            held = issued_mark(self.issued, robot)
            if held is None:
                return (f"identity {robot!r} was not handed out (swarm join RUN_DIR hands "
                        "out one of the run's spare identities)")
            if mark and held != mark.encode():  # not the identity's latest claim
                return (f"identity {robot!r} is handed out under another mark than this "
                        "request's (handed out again since it was made?)")
        added = self.bound.get(session)
        if added is not None and added != robot:
            return f"this session added {added} already: one robot per session"
        return None

    def admitted(self, robot: str, session: str, added: bool = True, mark: str = "") -> None:
        """``session`` has added ``robot`` (``added``) or drives it, parked, again (a
        robot of the config may be one: it stays one); ``mark``: the request's, which
        :meth:`refusal` found to be the identity's ("": the identity's as world reads it
        now, even an empty one a claim is still writing)."""
        if session in self.bound or len(self.bound) < MAX_KEYS:
            self.bound[session] = robot
        if added:
            self.joiners.added.add(robot)
        if self.issued is not None:
            held = mark.encode() if mark else issued_mark(self.issued, robot)
            if held is not None:
                self.marks[robot] = held

    def free(self, robot: str) -> None:
        """``robot``'s joiner never announced itself: its session may add another and its
        identity may be handed out again (its robot stays, parked)."""
        for session in [s for s, r in self.bound.items() if r == robot]:
            del self.bound[session]
        if self.issued is not None:
            with contextlib.suppress(OSError):
                mark_returned(self.issued, robot, self.marks.pop(robot, None))
