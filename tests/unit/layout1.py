"""Layout 1 of the log, made from today's records: what the release before layout 2 wrote.

That release logged a run of at most ``[log] per_robot_max`` robots per robot
(``pose/<robot>``, the bytes world's per-robot pose message had; ``cmd/<robot>``,
each command as sent) and a larger one per tick (world's ``poses`` as it crossed
the bus, and ``cmds``). :class:`Layout1` turns the records of layout 2 (the clock,
``notes``, ``cmds``) back into those, byte for byte (tests/unit/test_old_logs.py
holds it to the logs that release wrote): the log tools' tests write logs of
either layout with it, and ``tools/bench/bench_logs.py`` measures that release's
bytes a tick.
"""

from __future__ import annotations

from typing import Any

from swarm.bus.codec import decode, encode, pose_msg_of_body

#: A log record: (key leaf, sim time s, payload).
Record = tuple[str, float, bytes]


class Layout1:
    """Today's records of a tick as layout 1 held them: per robot or per tick."""

    def __init__(self, per_robot: bool) -> None:
        self.per_robot = per_robot
        self.clock: dict[str, Any] = {}

    def __call__(self, leaf: str, t: float, data: bytes) -> list[Record]:
        """The layout-1 records of one record of today's (a clock, path, event: itself)."""
        if leaf == "clock":
            self.clock = decode(data)
        elif leaf == "notes":
            msg = decode(data)
            bodies = {r: {"x": p[0], "y": p[1], "theta": p[2], **msg["notes"].get(r, {})}
                      for r, p in self.clock["poses"].items()}
            if not self.per_robot:
                return [("poses", t, encode({"tick": msg["tick"], "t": msg["t"],
                                             "robots": bodies}))]
            return [(f"pose/{r}", t, pose_msg_of_body(msg["tick"], msg["t"], body))
                    for r, body in bodies.items()]
        elif leaf == "cmds" and self.per_robot:
            return [(f"cmd/{r}", float(decode(cmd)["t"]), cmd) for r, cmd in decode(data)["cmds"]]
        return [(leaf, t, data)]
