"""``swarm log view FILE``: a terminal UI for a run log (textual).

Channels with counts and rates on the left; on the right a map of the robots
and their trails at the time cursor, each robot's distance error over the run
with the cursor marked, and the message of the selected channel at the cursor.
Nothing is loaded up front but the summary: the map, trails and inspector read
the few messages they show through the file's chunk index, and the error
curves are sampled in a background worker, so a log of millions of messages
opens at once.
"""

from __future__ import annotations

import json
import math
import shlex
from pathlib import Path
from typing import Any, ClassVar

from rich.text import Text
from textual import work
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import DataTable, Footer, Header, Static

from swarm.logs.reader import RunLog, decode_payload, leader_goal, short_topic
from swarm.model.formation import robot_errors

HELP = ("←/→ 0.5 s · shift+←/→ 5 s · home/end · space play/pause · +/− speed · "
        "↑/↓ channel · f the command that forks the run here · q quit")
SPARK = " ▁▂▃▄▅▆▇█"
TRAIL_S = 10.0


def sparkline(values: list[float], width: int, cursor: float | None) -> Text:
    """Log-scaled sparkline of errors (1 mm … 10 m), cursor position marked."""
    if not values:
        return Text("…")
    n = len(values)
    cells = [values[min(n - 1, int(i * n / width))] for i in range(width)]
    text = Text()
    for i, v in enumerate(cells):
        level = 0 if v <= 1e-3 else min(8, int((math.log10(v) + 3) / 4 * 8) + 1)
        style = "bold reverse" if cursor is not None and i == int(cursor * (width - 1)) else (
            "red" if v > 0.1 else "green")
        text.append(SPARK[level], style=style)
    return text


def fork_command(path: Path, t_s: float) -> str:
    """``swarm up --from FILE --at T``: the run of the log at ``path`` forked at sim time
    ``t_s`` (to the microsecond: a tick's time, without float noise)."""
    at = f"{t_s:.6f}".rstrip("0").rstrip(".")
    return f"swarm up --from {shlex.quote(str(path))} --at {at}"


class SizedView(Static):
    """A view drawn to its own size: drawn again whenever layout gives it a new one
    (a first draw can come before layout, at size 0)."""

    def __init__(self, redraw: str, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._redraw = redraw

    def on_resize(self) -> None:
        getattr(self.app, self._redraw)()


class LogViewer(App[None]):
    CSS = """
    #channels { width: 46; }
    #map { height: 1fr; border: round $accent; }
    #errors { height: auto; border: round $accent; }
    #inspector { height: 12; border: round $accent; overflow-y: auto; }
    """
    BINDINGS: ClassVar[list[Binding | tuple[str, str] | tuple[str, str, str]]] = [
        Binding("left", "step(-0.5)", "−0.5 s", priority=True),
        Binding("right", "step(0.5)", "+0.5 s", priority=True),
        Binding("shift+left", "step(-5)", "−5 s", priority=True),
        Binding("shift+right", "step(5)", "+5 s", priority=True),
        Binding("home", "jump(0)", "start", priority=True),
        Binding("end", "jump(1)", "end", priority=True),
        Binding("space", "play", "play/pause", priority=True),
        Binding("plus", "speed(2)", "faster"),
        Binding("minus", "speed(0.5)", "slower"),
        Binding("f", "fork", "fork"),
        Binding("question_mark", "help", "help"),
        Binding("q", "quit", "quit"),
    ]

    def __init__(self, path: str | Path) -> None:
        super().__init__()
        self.path = Path(path)
        self.log_file = RunLog(self.path)
        self.start_ns, self.end_ns = self.log_file.time_range_ns()
        self.cursor_ns = self.start_ns
        self.playing = False
        self.speed = 1.0
        self.topic = ""
        self.cfg = self.log_file.config()
        self.clock_topic = self.log_file.topic("clock")
        self.curves: dict[str, list[float]] = {}
        self.fork_shown = ""  # the last fork command shown (key f)
        self.title = f"swarm log view · {self.path.name}"
        self.sub_title = (f"{(self.end_ns - self.start_ns) / 1e9:.1f} s simulated · "
                          f"{self.log_file.message_count():,} messages")

    # -- layout ---------------------------------------------------------------
    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal():
            yield DataTable(id="channels", cursor_type="row", zebra_stripes=True)
            with Vertical():
                yield SizedView("refresh_map", id="map")
                yield SizedView("refresh_errors", id="errors")
                yield Static(id="inspector")
        yield Footer(compact=True)

    def on_mount(self) -> None:
        table = self.query_one("#channels", DataTable)
        table.add_columns("channel", "msgs", "Hz")
        duration = max((self.end_ns - self.start_ns) / 1e9, 1e-9)
        for c in sorted(self.log_file.channels(), key=lambda c: c.topic):
            short = short_topic(c.topic)
            table.add_row(short, f"{c.count:,}", f"{c.count / duration:.1f}", key=c.topic)
        table.focus()
        self.set_interval(0.1, self._tick_play)
        self.load_curves()
        self.refresh_views()

    # -- actions --------------------------------------------------------------
    def _move(self, ns: int) -> None:
        self.cursor_ns = max(self.start_ns, min(self.end_ns, ns))
        self.refresh_views()

    def action_step(self, seconds: float) -> None:
        self._move(self.cursor_ns + round(seconds * 1e9))

    def action_jump(self, where: int) -> None:
        self._move(self.start_ns if where == 0 else self.end_ns)

    def action_play(self) -> None:
        self.playing = not self.playing

    def action_speed(self, factor: float) -> None:
        self.speed = min(64.0, max(0.125, self.speed * factor))
        self.notify(f"playback ×{self.speed:g}")

    def action_fork(self) -> None:
        """Show (and copy, where the terminal lets it) the command that starts a run from
        this log's state at the cursor's tick: ``swarm up --from FILE --at T``."""
        at = self.log_file.at(self.clock_topic, self.cursor_ns) if self.clock_topic else None
        t = float(at.msg["t"]) if at is not None else self.cursor_ns / 1e9
        self.fork_shown = fork_command(self.path, t)
        self.copy_to_clipboard(self.fork_shown)
        self.notify(self.fork_shown, title="fork the run here", timeout=20)

    def action_help(self) -> None:
        self.notify(HELP, title="keys", timeout=8)

    def _tick_play(self) -> None:
        if self.playing:
            if self.cursor_ns >= self.end_ns:
                self.playing = False
            else:
                self._move(self.cursor_ns + round(0.1 * self.speed * 1e9))

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        self.topic = str(event.row_key.value)
        self.refresh_inspector()

    # -- views ----------------------------------------------------------------
    def refresh_views(self) -> None:
        self.refresh_map()
        self.refresh_errors()
        self.refresh_inspector()

    def poses_at(self, ns: int) -> dict[str, list[float]]:
        if self.clock_topic is None:
            return {}
        m = self.log_file.at(self.clock_topic, ns)
        return {} if m is None else m.msg["poses"]

    def refresh_map(self) -> None:
        widget = self.query_one("#map", Static)
        t = (self.cursor_ns - self.start_ns) / 1e9
        header = Text(f"t = {t:7.2f} s   {'▶ playing' if self.playing else '❚❚ paused'}"
                      f" ×{self.speed:g}\n", style="bold")
        if self.cfg is None or self.clock_topic is None:
            widget.update(header + Text("(no config or clock channel in this log)"))
            return
        width = max(20, (widget.size.width or 70) - 2)
        height = max(8, (widget.size.height or 20) - 3)
        xmin, ymin, xmax, ymax = self.cfg.bounds
        sx, sy = (width - 1) / (xmax - xmin), (height - 1) / (ymax - ymin)
        grid = [[(" ", "") for _ in range(width)] for _ in range(height)]

        def put(x: float, y: float, ch: str, style: str) -> None:
            i, j = round((x - xmin) * sx), round((ymax - y) * sy)
            if 0 <= i < width and 0 <= j < height:
                grid[j][i] = (ch, style)

        for ox, oy in self.cfg.world.obstacles:
            for dx in (-0.4, 0.0, 0.4):
                for dy in (-0.4, 0.0, 0.4):
                    put(ox + dx, oy + dy, "█", "grey50")
        put(self.cfg.leader.goal[0], self.cfg.leader.goal[1], "★", "green")
        start = max(self.start_ns, self.cursor_ns - round(TRAIL_S * 1e9))
        for k, m in enumerate(self.log_file.messages([self.clock_topic], start_ns=start,
                                                     end_ns=self.cursor_ns)):
            if k % 4:
                continue
            for robot, p in m.msg["poses"].items():
                put(p[0], p[1], "·", "red" if robot == "leader" else "yellow")
        for robot, p in self.poses_at(self.cursor_ns).items():
            label = "L" if robot == "leader" else robot[-1]
            put(p[0], p[1], label, "bold red" if robot == "leader" else "bold yellow")
        body = Text()
        for row in grid:
            for ch, style in row:
                body.append(ch, style=style or None)
            body.append("\n")
        widget.update(header + body)

    def refresh_errors(self) -> None:
        widget = self.query_one("#errors", Static)
        if not self.curves:
            widget.update(Text("distance errors: sampling…", style="dim"))
            return
        frac = (self.cursor_ns - self.start_ns) / max(self.end_ns - self.start_ns, 1)
        width = max(20, (widget.size.width or 80) - 16)
        text = Text("distance error, log scale 1 mm … 10 m (red > 0.1 m)\n", style="dim")
        for robot, values in self.curves.items():
            text.append(f"{robot:>8} ", style="bold")
            text.append_text(sparkline(values, width, frac))
            text.append(f" {values[min(len(values) - 1, int(frac * len(values)))]:.3f}\n")
        widget.update(text)

    def refresh_inspector(self) -> None:
        widget = self.query_one("#inspector", Static)
        if not self.topic:
            widget.update("select a channel")
            return
        m = self.log_file.at(self.topic, self.cursor_ns)
        if m is None:
            widget.update(f"{self.topic}: no message")
            return
        body = decode_payload(m.encoding, m.data)
        short = short_topic(self.topic)
        widget.update(Text(f"{short}  t = {m.t:.3f} s  #{m.sequence}\n", style="bold")
                      + Text(json.dumps(body, indent=1)[:3000]))

    @work(thread=True, exclusive=True)
    def load_curves(self, samples: int = 160) -> None:
        """Sample each robot's distance error at evenly spaced times (own file handle)."""
        if self.cfg is None or self.clock_topic is None:
            return
        curves: dict[str, list[float]] = {}
        with RunLog(self.path) as log:
            slots, goal = log.slots(self.cfg), leader_goal(self.cfg)
            refs = log.references(self.cfg)
            for k in range(samples):
                ns = self.start_ns + (self.end_ns - self.start_ns) * k // max(samples - 1, 1)
                m = log.at(self.clock_topic, ns)
                poses = {} if m is None else {r: tuple(p) for r, p in m.msg["poses"].items()}
                if "leader" not in poses:
                    continue
                for robot, (dist, _angle) in robot_errors(goal, poses, slots, refs).items():
                    curves.setdefault(robot, []).append(dist)
        self.call_from_thread(self._curves_ready, curves)

    def _curves_ready(self, curves: dict[str, list[float]]) -> None:
        self.curves = curves
        self.refresh_errors()

    def on_unmount(self) -> None:
        self.log_file.close()

