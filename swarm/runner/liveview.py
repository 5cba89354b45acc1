"""What the launcher shows while a run goes: sim time, RTF, robots as they come and go."""

from __future__ import annotations

import time
from typing import Any

from rich.console import Group
from rich.table import Table
from rich.text import Text

from swarm.bus.messages import ClockMsg
from swarm.model.scenario import Scenario, Slot
from swarm.model.world import World

#: Event kinds shown as a notice line under the table, and how many lines stay.
NOTICE_KINDS = ("join", "leave", "leader_lost", "stalled", "rejoin", "collision",
                "refused")
NOTICE_LINES = 6


class LiveView:
    """The launcher's view of a run, fed with clock messages and events."""

    def __init__(self, name: str, sc: Scenario, run: str, preset: str = "swarm") -> None:
        self.name = name
        self.preset = preset
        self.run = run
        self.world = World.from_scenario(sc)
        self.tick = 0
        self.t = 0.0
        self.wall0 = time.monotonic()
        self.first_tick_wall: float | None = None
        self.status: dict[str, str] = {}
        self.notices: list[str] = []
        self.rejected = 0  # payloads refused by any node of the run so far

    def on_clock(self, clock: ClockMsg) -> None:
        """A clock of world: its tick, time and every robot's pose."""
        self.tick, self.t = clock.tick, clock.t
        self.started()
        self.world.poses.update(clock.poses.as_dict())

    def started(self) -> None:
        """The lockstep has begun (world's ``start``, which comes just before its first
        clock): from now on, the wall time counts as the lockstep's."""
        if self.first_tick_wall is None:
            self.first_tick_wall = time.monotonic()

    def on_event(self, kind: str, msg: dict[str, Any]) -> None:
        """An event of world: robots' status and a notice line."""
        robot = msg.get("robot", "")
        if kind == "start":
            self.started()
        elif kind == "join":
            self.world.slots[robot] = Slot(float(msg["d"]), float(msg["phi"]))
            self.status[robot] = "joined"
        elif kind in ("leave", "leader_lost") and robot:
            self.status[robot] = "parked (controller gone)"
        elif kind == "stalled":
            self.status[robot] = "parked (controller stalled)"
        elif kind == "rejoin":
            self.status[robot] = "rejoined"
        elif kind == "stale":
            self.status[robot] = "stale: stopped" if msg["stale"] else ""
        if kind in NOTICE_KINDS:
            self.notice(f"t = {float(msg.get('t', 0.0)):6.2f} s  {kind} "
                        + " ".join(f"{k}={v}" for k, v in msg.items()
                                   if k in ("robot", "token", "a", "b", "reason")))

    def notice(self, text: str) -> None:
        """Add a line under the table (the last NOTICE_LINES stay)."""
        self.notices = [*self.notices, text][-NOTICE_LINES:]

    def render(self) -> Group:
        """The header line, the robots' table and the notices."""
        wall = time.monotonic() - self.wall0
        rtf = self.t / wall if wall > 0 else 0.0
        head = Text(f"{self.name} ({self.preset}) · run {self.run} · sim {self.t:7.2f} s · tick "
                    f"{self.tick} · wall {wall:5.1f} s · real-time factor {rtf:5.1f}×"
                    + (f" · rejected {self.rejected}" if self.rejected else ""))
        table = Table(show_header=True, header_style="bold")
        table.add_column("robot")
        table.add_column("pose", justify="right")
        table.add_column("to goal / slot m", justify="right")
        table.add_column("status")
        for rid, pose in self.world.poses.items():
            known = rid == "leader" or rid in self.world.slots
            dist = f"{self.world.distance_to_target(rid):.3f}" if known else "—"
            table.add_row(rid, f"{pose[0]:6.2f} {pose[1]:6.2f} {pose[2]:+.2f}", dist,
                          self.status.get(rid, ""))
        return Group(head, table, *(Text(n, style="yellow") for n in self.notices))
