"""``swarm log export FILE --format csv``: one row per robot per tick, for pandas or a sheet.

Columns: ``t`` (s), ``tick``, ``robot``, ``x``, ``y`` (m), ``theta`` (rad) from the
tick's clock; ``v`` (m/s), ``omega`` (rad/s): the command the robot's controller
sent for that tick (empty if none was logged); ``distance_error_m``,
``angle_error_rad``: the paper's metrics (leader: to its goal pose; follower: to
its slot), as ``swarm log plot`` draws them.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from swarm.bus.codec import decode
from swarm.files import write_text_atomic
from swarm.logs.reader import RunLog, leader_goal
from swarm.model.formation import robot_errors

COLUMNS = ("t", "tick", "robot", "x", "y", "theta", "v", "omega", "distance_error_m",
           "angle_error_rad")


def export_csv(path: Path, out: Path | None = None) -> tuple[Path, int]:
    """Write the CSV (atomically) next to the log, or to ``out``; (its path, rows)."""
    out = out or path.with_suffix(".csv")
    if out.resolve() == path.resolve():
        raise ValueError(f"-o: {out} is the log itself; give another file")
    with RunLog(path) as log:
        cfg = log.config()
        if cfg is None:
            raise ValueError(f"{path}: the log has no config in its metadata")
        slots, goal = log.slots(cfg), leader_goal(cfg)
        refs = log.references(cfg)
        commands: dict[tuple[str, int], tuple[float, float]] = {}
        for c in log.channels():
            if c.topic.startswith("swarm/") and "/cmd/" in c.topic:
                robot = c.topic.rsplit("/", 1)[1]
                for m in log.messages([c.topic]):
                    commands[(robot, int(m.msg["tick"]))] = (m.msg["v_lin"], m.msg["omega"])
        batched = log.topic("cmds")  # a run logged per tick: a tick's commands at once
        for m in log.messages([batched] if batched else []):
            for robot, data in m.msg["cmds"]:
                cmd = decode(data)
                commands[(robot, int(cmd["tick"]))] = (cmd["v_lin"], cmd["omega"])
        text, rows = io.StringIO(), 0
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(COLUMNS)
        clock = log.topic("clock")
        for m in log.messages([clock] if clock else []):
            tick, t = int(m.msg["tick"]), float(m.msg["t"])
            poses = {r: (p[0], p[1], p[2]) for r, p in m.msg["poses"].items()}
            errors = robot_errors(goal, poses, slots, refs) if "leader" in poses else {}
            for robot, (x, y, theta) in poses.items():
                v, omega = commands.get((robot, tick), ("", ""))
                dist, ang = errors.get(robot, ("", ""))
                writer.writerow((t, tick, robot, x, y, theta, v, omega, dist, ang))
                rows += 1
    write_text_atomic(out, text.getvalue())
    return out, rows
