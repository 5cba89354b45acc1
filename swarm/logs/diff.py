"""``swarm log diff A B``: where two runs part, and how far apart their robots go.

The first lockstep message in which the two logs differ (:func:`swarm.logs.compare.
divergence_of`: its tick, channel, robot and fields), then for every robot both
runs hold the distance between its two positions at each tick both logs' clocks
hold, a figure of those distances against time, and per robot the largest and the
last. A log that starts at a later tick than the other (a fork starts at its fork
tick) is compared from its start: the ticks before are the other run's alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from rich.console import Group, RenderableType
from rich.table import Table
from rich.text import Text

from swarm.bus.codec import CodecError, decode
from swarm.logs.compare import Divergence, divergence_of, lockstep_streams
from swarm.logs.export.table import check_schema
from swarm.logs.figure import save_figure
from swarm.logs.reader import RunLog, require_summary

#: (x m, y m) of every robot of a tick.
Positions = dict[str, tuple[float, float]]


@dataclass(frozen=True)
class RunSide:
    """One of the two logs: its lockstep messages and every clock's (t s, positions)."""

    path: Path
    streams: dict[str, list[bytes]]
    clocks: dict[int, tuple[float, Positions]]

    @property
    def first_tick(self) -> int:
        """Its first clock's tick."""
        return min(self.clocks)

    @property
    def last_tick(self) -> int:
        """Its last clock's tick."""
        return max(self.clocks)


def load_run(path: Path) -> RunSide:
    """What :func:`diff_runs` needs of the log at ``path``; ValueError (one line) for a
    log that is not a finished run log."""
    with RunLog(path) as log:
        require_summary(log)
        check_schema(log)
    streams = lockstep_streams(path)
    clocks: dict[int, tuple[float, Positions]] = {}
    try:
        for data in streams.get("clock", []):
            msg = decode(data)
            clocks[int(msg["tick"])] = (float(msg["t"]), {
                r: (float(p[0]), float(p[1])) for r, p in msg["poses"].items()})
    except (CodecError, KeyError, TypeError, ValueError, IndexError) as exc:
        raise ValueError(f"{path}: a clock that is not one ({exc})") from None
    if not clocks:
        raise ValueError(f"{path}: the log has no clock: not a run's log")
    return RunSide(path, streams, clocks)


@dataclass
class RunDiff:
    """Two runs side by side: where they part (None: nowhere), the tick compared from
    (the later start), and per robot its distance (m) between the runs at each common
    tick (``ticks``, at times ``t_s``; NaN where one run does not hold it)."""

    a: RunSide
    b: RunSide
    divergence: Divergence | None
    from_tick: int
    ticks: list[int] = field(default_factory=list)
    t_s: list[float] = field(default_factory=list)
    distance_m: dict[str, list[float]] = field(default_factory=dict)

    @property
    def identical(self) -> bool:
        """The same lockstep messages at every tick compared, and the same ticks."""
        return self.divergence is None


def diff_runs(a: RunSide, b: RunSide) -> RunDiff:
    """Compare two logs (see the module docstring); ValueError for a malformed message."""
    start = max(a.first_tick, b.first_tick)
    try:
        parted = divergence_of(a.streams, b.streams, start)
    except ValueError as exc:
        raise ValueError(f"{a.path} or {b.path}: {exc}") from None
    out = RunDiff(a, b, parted, start)
    common = sorted(k for k in a.clocks if k in b.clocks and k >= start)
    robots = [r for r in dict.fromkeys(r for k in common for r in a.clocks[k][1])
              if any(r in b.clocks[k][1] for k in common)]
    out.distance_m = {r: [] for r in robots}
    for k in common:
        t, pa = a.clocks[k]
        pb = b.clocks[k][1]
        out.ticks.append(k)
        out.t_s.append(t)
        for r in robots:
            here = r in pa and r in pb
            out.distance_m[r].append(math.dist(pa[r], pb[r]) if here else math.nan)
    return out


def render_diff(d: RunDiff) -> RenderableType:
    """The summary: both logs' ticks, where they part, each robot's distances."""
    head = Table.grid(padding=(0, 2))
    head.add_column(style="bold")
    head.add_column()
    for name, side in (("A", d.a), ("B", d.b)):
        head.add_row(name, f"{side.path}: ticks {side.first_tick} … {side.last_tick}")
    if d.a.first_tick != d.b.first_tick:
        later = "A" if d.a.first_tick > d.b.first_tick else "B"
        head.add_row("from", f"tick {d.from_tick}: {later} starts there (a fork?), the "
                             "ticks before are the other's alone")
    if d.divergence is None:
        head.add_row("result", Text("identical: the same lockstep messages, byte for byte",
                                    style="bold green"))
        return head
    p = d.divergence
    said = p.where if p.fields else p.describe()  # the fields: in their own table
    head.add_row("result", Text(f"they part at {said}", style="bold red"))
    parts: list[RenderableType] = [head]
    if d.divergence.fields:
        parts += [Text(""), _fields_table(d.divergence)]
    if d.distance_m:
        parts += [Text(""), _distance_table(d)]
    return Group(*parts)


def _fields_table(p: Divergence) -> Table:
    table = Table(title=f"the fields of {p.channel} that differ", title_justify="left")
    for column in ("field", "A", "B"):
        table.add_column(column, no_wrap=True)
    for name, x, y in p.fields[:12]:
        table.add_row(name, repr(x) if isinstance(x, float) else str(x),
                      repr(y) if isinstance(y, float) else str(y))
    if len(p.fields) > 12:
        table.add_row(f"… {len(p.fields) - 12} more", "", "")
    return table


def _distance_table(d: RunDiff) -> Table:
    table = Table(title="distance between the runs' positions (m)", title_justify="left")
    table.add_column("robot", no_wrap=True)
    for column in ("apart from t (s)", "largest", "at t (s)", "at the end"):
        table.add_column(column, justify="right", no_wrap=True)
    for robot, values in d.distance_m.items():
        known = [(v, t) for v, t in zip(values, d.t_s, strict=True) if not math.isnan(v)]
        if not known:
            continue
        top, when = max(known, key=lambda vt: vt[0])  # the first time it is reached
        apart = next((f"{t:.2f}" for v, t in known if v > 0), "never")
        table.add_row(robot, apart, f"{top:.3g}", f"{when:.2f}" if top > 0 else "—",
                      f"{known[-1][0]:.3g}")
    return table


def plot_diff(d: RunDiff, out: Path) -> Path:
    """Each robot's distance between the runs against time, the parting marked, into the
    figure ``out`` (a path from :func:`~swarm.logs.figure.figure_path`); returns it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 5))
    for robot, values in d.distance_m.items():
        ax.plot(d.t_s, values, lw=1.4, color="tab:red" if robot == "leader" else None,
                label=robot)
    p = d.divergence
    if p is not None and p.t is not None:
        ax.axvline(p.t, color="0.3", ls=":", lw=1, label=f"they part (tick {p.tick})")
    ax.set_yscale("symlog", linthresh=1e-3)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel("distance between the runs (m)")
    ax.set_title(f"{_short(d.a.path)} against {_short(d.b.path)}: "
                 + ("identical" if d.identical else "each robot's distance"))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return save_figure(fig, out)


def _short(path: Path) -> str:
    return "/".join(path.parts[-2:])
