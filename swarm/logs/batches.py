"""The log's ``cmds`` channel: every command of a tick in one record (swarm.logs.layout).

A run logs one ``cmds`` message per tick k: ``cmds_msg(k, t_k, [(robot, its
cmd/<robot> payload), ...])``, the commands computed for tick k in the order of
tick k's clock. The in-process run writes it
as it goes (it has every command of the tick at once). The recorder of a
distributed run receives the commands in world's relay, in the order they came
and grouped by when they came; :class:`CommandBatches` puts them back into that
per-tick message, so both logs hold the same bytes.

When a tick's commands are all in: world waits for every due command of tick k
before it moves on, and relays them after the clock of tick k + 1. So once the
clock of tick k + 2 is in (the recorder reads world's messages in world's order),
tick k's are. A command that comes later still (one world did not wait for,
e.g. from a controller that started before world saw it) is written in a
``cmds`` message of its tick of its own, at the next clock: no command is lost,
but such a run's log is not byte for byte the in-process one's.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from swarm.bus.codec import cmds_msg

#: A tick's message for the log: (tick, sim time s, payload).
Batch = tuple[int, float, bytes]
#: How many ticks back the clocks' orders are kept (for a late command's batch).
ORDERS_KEPT = 64


@dataclass
class CommandBatches:
    """Commands by tick until their tick's batch is due (see the module docstring)."""

    _pending: dict[int, list[tuple[str, bytes]]] = field(default_factory=dict)
    _time: dict[int, float] = field(default_factory=dict)
    _order: dict[int, dict[str, int]] = field(default_factory=dict)

    def clock(self, tick: int, robots: Sequence[str]) -> list[Batch]:
        """The clock of ``tick`` is in, with ``robots`` in its order: the batches that
        are due now (those of ticks up to ``tick`` − 2), oldest first."""
        self._order[tick] = {r: k for k, r in enumerate(robots)}
        for old in [k for k in self._order if k < tick - ORDERS_KEPT]:
            del self._order[old]  # a straggler of a tick that old is sorted by name
        return self._take(lambda k: k <= tick - 2)

    def add(self, robot: str, tick: int, t: float, data: bytes) -> None:
        """A command (``cmd/<robot>`` payload ``data``) computed for ``tick`` at ``t`` s."""
        self._pending.setdefault(tick, []).append((robot, data))
        self._time.setdefault(tick, t)

    def rest(self) -> list[Batch]:
        """Every batch still held (the end of the run), oldest first."""
        return self._take(lambda _k: True)

    def _take(self, due: Callable[[int], bool]) -> list[Batch]:
        out: list[Batch] = []
        for k in sorted(k for k in self._pending if due(k)):
            entries, t = self._pending.pop(k), self._time.pop(k)
            order = self._order.get(k, {})
            # the clock's order; a robot not in it after, by name; a robot's own in turn
            entries.sort(key=lambda e: (order.get(e[0], len(order)), e[0]))
            out.append((k, t, cmds_msg(k, t, entries)))
        return out
