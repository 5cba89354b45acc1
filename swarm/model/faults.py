"""Network faults in simulated time: latency, jitter, loss (Bernoulli, bursts).

A simulated link carries one message per tick from a sender to a receiver.
Every draw for message ``seq`` on link ``name`` comes from a hash of
(run seed, link name, seq), so a run is reproducible bit for bit, fault
pattern included, however the OS schedules the processes, and the same draws
serve the distributed and the in-process run.

- delay = latency + jitter, jitter uniform on [−j, j] or normal with σ = j,
  the delay clipped at 0. Unless ``reorder`` is set, a message is never
  delivered before one sent earlier on the same link (its delivery time is
  raised to its predecessor's).
- a window: the faults act on messages sent in [after_s, until_s) only (a link
  that fails at t = 10 s, or recovers).
- loss: Bernoulli with probability ``dropout``, or Gilbert–Elliott: a good and
  a bad state, good → bad with probability p, bad → good with probability r
  (mean burst length 1/r), loss probability ``loss_good`` / ``loss_bad`` in each.

The lockstep itself is not faulted: the fault layer sits on the receiving side
and decides what the *simulated* receiver sees and when.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import struct
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from swarm.model.snapshot import Fields, SnapshotError, array, integer, number

_SCALE = 1.0 / 2**64


@dataclass(frozen=True)
class Burst:
    """Gilbert–Elliott loss: a good and a bad state, one transition draw per message.

    ``p``: probability per message of going good → bad; ``r``: of going bad → good
    (mean burst length 1/r messages); ``loss_good``, ``loss_bad``: loss probability
    of a message in each state.
    """

    p: float  # good → bad
    r: float  # bad → good
    loss_good: float = 0.0
    loss_bad: float = 1.0


@dataclass(frozen=True)
class LinkSpec:
    """The fault model of one link.

    ``latency_s``: fixed delay (simulated s); ``jitter_s``: half-width j of a uniform
    jitter on [−j, j], or σ of a normal one (s); ``jitter``: ``"uniform"`` or
    ``"normal"``; ``dropout``: Bernoulli loss probability per message (unused when
    ``burst`` is set); ``burst``: Gilbert–Elliott loss instead; ``reorder``: let a
    message overtake one sent earlier; ``after_s``, ``until_s``: the faults act on
    messages sent in [after_s, until_s) (simulated s).
    """

    latency_s: float = 0.0
    jitter_s: float = 0.0
    jitter: str = "uniform"  # or "normal"
    dropout: float = 0.0
    burst: Burst | None = None
    reorder: bool = False
    after_s: float = 0.0  # the faults act on messages sent in [after_s, until_s)
    until_s: float = math.inf

    @property
    def is_perfect(self) -> bool:
        """True when the link neither delays nor loses a message."""
        return (self.latency_s == 0 and self.jitter_s == 0 and self.dropout == 0
                and self.burst is None)

    def active(self, t: float) -> bool:
        """Whether the faults act on a message sent at sim time ``t`` (s)."""
        return self.after_s <= t < self.until_s


@dataclass(frozen=True)
class LinkOverride:
    """A link's or a group's departures from the run-wide :class:`LinkSpec`.

    A field left ``None`` keeps the value of the level below (run-wide, then group).
    Units as in :class:`LinkSpec`.
    """

    latency_s: float | None = None
    jitter_s: float | None = None
    jitter: str | None = None
    dropout: float | None = None
    burst: Burst | None = None
    reorder: bool | None = None
    after_s: float | None = None
    until_s: float | None = None


#: The links world talks over, and the groups a config may fault at once.
FOLLOWER_GROUPS = ("world->followers", "followers->world")


@dataclass(frozen=True)
class FaultPlan:
    """Every link's fault model: run-wide, then per group, then per link.

    Links: ``world->leader``, ``leader->world``, ``world->ID``, ``ID->world``
    for follower ID; groups: ``world->followers``, ``followers->world``.
    ``staleness_s``: how long world holds a command before it stops the robot (s).
    """

    base: LinkSpec = LinkSpec()
    overrides: Mapping[str, LinkOverride] = field(default_factory=dict)
    staleness_s: float = 1.0

    def link(self, name: str) -> LinkSpec:
        """The fault model of link ``name`` (e.g. ``world->f1``)."""
        src, _, dst = name.partition("->")
        group = None
        if dst not in ("world", "leader"):
            group = FOLLOWER_GROUPS[0]
        elif src not in ("world", "leader"):
            group = FOLLOWER_GROUPS[1]
        spec = self.base
        for key in (group, name):
            override = self.overrides.get(key) if key else None
            if override is not None:
                spec = dataclasses.replace(spec, **{
                    f.name: getattr(override, f.name) for f in dataclasses.fields(override)
                    if getattr(override, f.name) is not None})
        return spec


def uniforms(seed: int, link: str, seq: int) -> tuple[float, float, float, float]:
    """Four independent uniforms in [0, 1) for message ``seq`` of ``link``."""
    digest = hashlib.blake2b(f"{seed}/{link}/{seq}".encode(), digest_size=32).digest()
    a, b, c, d = struct.unpack("<4Q", digest)
    return a * _SCALE, b * _SCALE, c * _SCALE, d * _SCALE


@dataclass(slots=True)
class Delivery:
    """A message on its way: ``seq`` on its link, ``sent_t`` and ``deliver_t``
    (simulated s), and the ``payload`` as sent."""

    seq: int
    sent_t: float
    deliver_t: float
    payload: Any

    def snapshot(self, pack: Pack) -> list[Any]:
        """``[seq, sent_t, deliver_t, pack(seq, payload)]``."""
        return [self.seq, self.sent_t, self.deliver_t, pack(self.seq, self.payload)]

    @classmethod
    def restored(cls, row: Any, field: str, unpack: Unpack, before: int) -> Delivery:
        """A delivery from :meth:`snapshot`'s row (``field``: its place, for errors), of a
        message sent before tick ``before`` (the snapshot's: its ``seq`` is lower)."""
        seq, sent_t, deliver_t, payload = array(row, field, 4)
        seq = integer(seq, f"{field}[0]", 0, before - 1)
        return cls(seq, number(sent_t, f"{field}[1]"), number(deliver_t, f"{field}[2]"),
                   unpack(seq, payload, f"{field}[3]"))


#: How a snapshot writes a message's payload: (seq, payload) -> a plain value.
Pack = Callable[[int, Any], Any]
#: How it reads one back: (seq, that value, its place in the snapshot) -> the payload.
Unpack = Callable[[int, Any, str], Any]


@dataclass
class FaultyLink:
    """The receiving side of one simulated link."""

    name: str
    spec: LinkSpec
    seed: int
    _bad: bool = False
    _last_deliver_t: float = -math.inf
    _queue: deque[Delivery] = field(default_factory=deque)
    dropped: int = 0
    delivered: int = 0
    perfect: bool = field(init=False)  # the spec neither delays nor loses a message

    def __post_init__(self) -> None:
        self.perfect = self.spec.is_perfect

    def draw(self, seq: int) -> tuple[bool, float]:
        """(dropped, delay s) for message ``seq``; advances the burst state."""
        s = self.spec
        u_loss, u_state, u_j1, u_j2 = uniforms(self.seed, self.name, seq)
        if s.burst is not None:
            b = s.burst
            self._bad = (u_state >= b.r) if self._bad else (u_state < b.p)
            lost = u_loss < (b.loss_bad if self._bad else b.loss_good)
        else:
            lost = u_loss < s.dropout
        jitter = 0.0
        if s.jitter_s > 0:
            if s.jitter == "normal":
                # Box–Muller; 1 − u keeps the log finite
                jitter = s.jitter_s * math.sqrt(-2.0 * math.log(1.0 - u_j1)) * \
                    math.cos(2.0 * math.pi * u_j2)
            else:
                jitter = s.jitter_s * (2.0 * u_j1 - 1.0)
        return lost, max(0.0, s.latency_s + jitter)

    def send(self, seq: int, sent_t: float, payload: Any) -> tuple[bool, float]:
        """Offer message ``seq`` (sent at ``sent_t``) to the link; returns (dropped, delay)."""
        if self.spec.is_perfect or not self.spec.active(sent_t):
            deliver_t = max(sent_t, self._last_deliver_t) if not self.spec.reorder else sent_t
            self._last_deliver_t = max(self._last_deliver_t, deliver_t)
            self._queue.append(Delivery(seq, sent_t, deliver_t, payload))
            self.delivered += 1
            return False, 0.0
        lost, delay = self.draw(seq)
        if lost:
            self.dropped += 1
            return True, delay
        deliver_t = sent_t + delay
        if not self.spec.reorder:
            deliver_t = max(deliver_t, self._last_deliver_t)
            self._last_deliver_t = deliver_t
        self._queue.append(Delivery(seq, sent_t, deliver_t, payload))
        self.delivered += 1
        return False, deliver_t - sent_t

    def took_at_once(self, count: int, last_sent_t: float) -> None:
        """A perfect link's state after ``count`` messages went straight through it, the
        last sent at ``last_sent_t`` (what :meth:`CommandInbox`'s shortcut would have left:
        world's, which takes a tick's commands in at once, settles its links so)."""
        self.delivered += count
        self._last_deliver_t = max(self._last_deliver_t, last_sent_t)

    def snapshot(self, pack: Pack) -> dict[str, Any]:
        """What the link holds (the messages under way, a burst's state, its counts)."""
        return {"bad": self._bad, "last_deliver_t": self._last_deliver_t,
                "dropped": self.dropped, "delivered": self.delivered,
                "queue": [d.snapshot(pack) for d in self._queue]}

    def restore(self, state: Fields, unpack: Unpack, before: int) -> None:
        """Take up :meth:`snapshot`'s state again (the spec stays this link's own); its
        messages were sent before tick ``before``."""
        self._bad = state.flag("bad")
        self._last_deliver_t = state.number("last_deliver_t", infinite=True)
        if self._last_deliver_t == math.inf:
            raise SnapshotError(f"{state.at}.last_deliver_t", "+inf is no delivery time")
        self.dropped = state.integer("dropped")
        self.delivered = state.integer("delivered")
        self._queue = deque(Delivery.restored(row, state.place("queue", i), unpack, before)
                            for i, row in enumerate(state.seq("queue")))

    def arrived(self, now: float, eps: float = 1e-9) -> list[Delivery]:
        """Every message delivered by sim time ``now``, in delivery order; removes them."""
        if self.spec.reorder:
            ready = sorted((d for d in self._queue if d.deliver_t <= now + eps),
                           key=lambda d: (d.deliver_t, d.seq))
            for d in ready:
                self._queue.remove(d)
            return ready
        out = []
        while self._queue and self._queue[0].deliver_t <= now + eps:
            out.append(self._queue.popleft())
        return out


class NewestValue:
    """What a receiver acts on: the newest message (by send time) that has arrived."""

    def __init__(self, link: FaultyLink) -> None:
        self.link = link
        self.latest: Delivery | None = None

    def snapshot(self, pack: Pack) -> dict[str, Any]:
        """The link's state and the newest message taken in (None: none yet)."""
        return {"link": self.link.snapshot(pack),
                "latest": None if self.latest is None else self.latest.snapshot(pack)}

    def restore(self, state: Fields, unpack: Unpack, before: int) -> None:
        """Take up :meth:`snapshot`'s state again: messages sent before tick ``before``
        (one of a later tick would be taken for the newest until then, every note saying
        so, and the link take no newer one)."""
        self.link.restore(state.sub("link"), unpack, before)
        latest = state.get("latest")
        self.latest = None if latest is None else \
            Delivery.restored(latest, f"{state.at}.latest", unpack, before)

    def update(self, now: float) -> Delivery | None:
        """Take in what arrived by sim time ``now`` (s); the newest message, or None yet."""
        if not self.link._queue:  # nothing under way
            return self.latest
        for d in self.link.arrived(now):
            if self.latest is None or d.seq > self.latest.seq:
                self.latest = d
        return self.latest

    def send_and_update(self, seq: int, sent_t: float, payload: Any, now: float
                        ) -> tuple[bool, float, Delivery | None]:
        """:meth:`FaultyLink.send` then :meth:`update`: (dropped, delay s, newest).

        On a perfect link with nothing under way, a message sent by ``now`` arrives
        as it is sent, so it is taken in without going through the link's queue
        (at 1,000 robots the queue cost two links' worth of Python a robot a tick);
        what it returns and the link's state after are the same either way.
        """
        link = self.link
        if link.perfect and not link._queue and link._last_deliver_t <= sent_t <= now:
            link._last_deliver_t = sent_t
            link.delivered += 1
            if self.latest is None or seq > self.latest.seq:
                self.latest = Delivery(seq, sent_t, sent_t, payload)
            return False, 0.0, self.latest
        dropped, delay = link.send(seq, sent_t, payload)
        return dropped, delay, self.update(now)
