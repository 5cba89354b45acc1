"""``swarm log info FILE``: what a run log holds, like ``mcap info`` / ``ros2 bag info``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console, Group
from rich.table import Table
from rich.text import Text

from swarm.logs.reader import RunLog, short_topic


@dataclass
class LogInfo:
    path: Path
    indexed: bool
    size_bytes: int
    duration_s: float
    start_s: float
    end_s: float
    messages: int
    channels: list[tuple[str, str, str, int, float]]  # topic, encoding, schema, count, Hz
    metadata: dict[str, dict[str, str]]
    robots: list[str]
    outcome: dict[str, Any] | None


def log_info(path: str | Path) -> LogInfo:
    path = Path(path)
    with RunLog(path) as log:
        start, end = log.time_range_ns()
        duration = (end - start) / 1e9
        rows = []
        for c in sorted(log.channels(), key=lambda c: c.topic):
            rate = c.count / duration if duration > 0 else 0.0
            rows.append((c.topic, c.encoding, c.schema, c.count, rate))
        robots = {c.topic.rsplit("/", 1)[1] for c in log.channels()
                  if c.topic.startswith("swarm/") and "/pose/" in c.topic}
        if not robots and (last_clock := log.last("clock")) is not None:
            robots = set(last_clock.msg.get("poses", {}))  # a run logged per tick
        ordered = sorted(robots, key=lambda r: (r != "leader", r))
        done = log.last("event/done")
        outcome = None if done is None else {k: v for k, v in done.msg.items()
                                             if k in ("completed", "reason", "ticks",
                                                      "sim_time_s", "parked", "collisions")}
        return LogInfo(path, log.indexed, path.stat().st_size, duration, start / 1e9,
                       end / 1e9, log.message_count(), rows, log.metadata(), ordered, outcome)


def render_info(info: LogInfo) -> Group:
    head = Table.grid(padding=(0, 2))
    head.add_column(style="bold")
    head.add_column()
    swarm_meta = info.metadata.get("swarm", {})
    head.add_row("file", f"{info.path} ({info.size_bytes / 1e6:.1f} MB)"
                 + ("" if info.indexed else "  [yellow]no summary: read by a scan "
                    "(truncated? see swarm log recover)[/]"))
    head.add_row("run", swarm_meta.get("run", "?"))
    head.add_row("config", f"{swarm_meta.get('config_path', '?')} (seed "
                 f"{swarm_meta.get('seed', '?')}, swarm {swarm_meta.get('version', '?')}, "
                 f"host {swarm_meta.get('host', '?')})")
    head.add_row("duration", f"{info.duration_s:.2f} s simulated "
                 f"({info.start_s:.2f} → {info.end_s:.2f})")
    head.add_row("messages", f"{info.messages:,} in {len(info.channels)} channels")
    head.add_row("robots", ", ".join(info.robots) or "—")
    if info.outcome is None:
        head.add_row("outcome", "[yellow]no event/done: the run did not finish[/]")
    else:
        o = info.outcome
        ok = o.get("completed") and not o.get("collisions") and not o.get("parked")
        head.add_row("outcome", ("[green]" if ok else "[red]") + f"{o.get('reason', '')}[/]"
                     + f"  (ticks {o.get('ticks', '?')}, collisions "
                     f"{len(o.get('collisions', []) or [])})")
    table = Table(title="channels (bus channels without the run's prefix swarm/<run>/)")
    table.add_column("topic", no_wrap=True)  # never cut: it is what tells channels apart
    table.add_column("encoding", no_wrap=True)
    table.add_column("schema", overflow="ellipsis", no_wrap=True)
    table.add_column("messages", justify="right", no_wrap=True)
    table.add_column("Hz", justify="right", no_wrap=True)
    for topic, enc, schema, count, rate in info.channels:
        table.add_row(short_topic(topic), enc, schema or "—", f"{count:,}", f"{rate:.2f}")
    return Group(head, Text(""), table)


def print_info(path: str | Path, console: Console) -> int:
    console.print(render_info(log_info(path)))
    return 0
