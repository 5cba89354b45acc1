"""A run log as one table: a row per robot per tick, columns as numpy arrays.

Every exporter (CSV, Parquet, ROS 2) and ``Result.to_frame()`` build on
:func:`run_table`, so they agree row for row. Poses come from each tick's
clock, which every log layout holds; commands from the per-tick ``cmds``
records (or the ``cmd/<robot>`` channels of a log of layout 1 per robot,
docs/protocol.md "The log"); the errors are the paper's
metrics (leader: to its goal pose; follower: to its formation slot, eq. (6)-(7)
as :func:`swarm.model.formation.robot_errors` computes them).

Structure of arrays: a column is one array over every row, a robot's rows are a
mask, never an object per row.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import msgpack
import numpy as np
import numpy.typing as npt

from swarm.bus.codec import SCHEMA_VERSION, CodecError, decode
from swarm.logs.reader import LogMessage, RunLog, leader_goal
from swarm.model.formation import robot_errors
from swarm.model.scenario import Scenario

#: The table's columns, in order, with their units (the CSV's header, Parquet's fields).
COLUMNS: tuple[tuple[str, str], ...] = (
    ("t", "s"), ("tick", ""), ("robot", ""), ("x", "m"), ("y", "m"), ("theta", "rad"),
    ("v", "m/s"), ("omega", "rad/s"), ("distance_error_m", "m"), ("angle_error_rad", "rad"))
#: The version of this table's layout (the Parquet file's ``swarm.table_version``).
TABLE_VERSION = 1

Floats = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RunTable:
    """One row per robot per tick, in the log's tick order and each clock's robot order.

    ``robot_code`` indexes ``robots`` (every robot, in order of first appearance).
    ``v``/``omega`` (m/s, rad/s) are the command the robot's controller sent for that
    tick, NaN where none was logged (``has_cmd`` False); the errors (m, rad) are NaN
    where unknown (``has_error`` False: no leader in that tick, or a robot without a
    slot). ``metadata``: the log's MCAP metadata records (``swarm``: run, seed,
    version, host, config_path, log_layout from layout 2 on; ``config``: ``toml``).
    """

    t: Floats
    tick: npt.NDArray[np.int64]
    robot_code: npt.NDArray[np.int32]
    robots: tuple[str, ...]
    x: Floats
    y: Floats
    theta: Floats
    v: Floats
    omega: Floats
    has_cmd: npt.NDArray[np.bool_]
    distance_error_m: Floats
    angle_error_rad: Floats
    has_error: npt.NDArray[np.bool_]
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)

    @property
    def rows(self) -> int:
        """The number of rows."""
        return len(self.t)

    @property
    def robot(self) -> npt.NDArray[np.object_]:
        """Each row's robot id (str)."""
        names = np.empty(len(self.robots), dtype=object)
        names[:] = self.robots
        return names[self.robot_code]

    def columns(self) -> dict[str, npt.NDArray[np.generic]]:
        """Every column of :data:`COLUMNS` by name, missing values as NaN (a frame's)."""
        return {"t": self.t, "tick": self.tick, "robot": self.robot, "x": self.x,
                "y": self.y, "theta": self.theta, "v": self.v, "omega": self.omega,
                "distance_error_m": self.distance_error_m,
                "angle_error_rad": self.angle_error_rad}


def run_table(path: Path) -> RunTable:
    """The table of the log at ``path``; ValueError (one line, naming the file) for a
    log without its config, or one written with a payload schema this swarm cannot read."""
    with RunLog(path) as log:
        cfg = log.config()
        if cfg is None:
            raise ValueError(f"{path}: the log has no config in its metadata")
        check_schema(log)
        try:
            commands = _commands(log)
            slots, goal = log.slots(cfg), leader_goal(cfg)
            refs = log.references(cfg)
            builder = _Builder()
            for tick, t, poses in _clocks(log):
                errors = robot_errors(goal, poses, slots, refs) if "leader" in poses else {}
                for robot, pose in poses.items():
                    builder.add(t, tick, robot, pose, commands.get((robot, tick)),
                                errors.get(robot))
        except (CodecError, KeyError, TypeError, IndexError) as exc:
            raise ValueError(f"{path}: a message that is not of a run log ({exc})") from None
        return builder.table(log.metadata())


def trajectory_table(scenario: Scenario, robot_ids: Sequence[str], ticks: Sequence[int],
                     times_s: Sequence[float], poses: Floats, commands: Floats,
                     metadata: dict[str, dict[str, str]] | None = None) -> RunTable:
    """The table of a run held in memory (the Python API's ``Result.to_frame()``): the
    same rows, columns and errors as :func:`run_table` of its log. ``poses`` is
    ticks × robots × 3 and ``commands`` ticks × robots × 2 over ``robot_ids``, NaN
    where a robot was not in the run yet (no row) or sent no command."""
    slots, refs = scenario.slot_map(), scenario.reference_map()
    builder = _Builder()
    for k, (tick, t) in enumerate(zip(ticks, times_s, strict=True)):
        here = [i for i, p in enumerate(poses[k]) if not np.isnan(p[0])]
        tick_poses = {robot_ids[i]: (float(poses[k, i, 0]), float(poses[k, i, 1]),
                                     float(poses[k, i, 2])) for i in here}
        errors = (robot_errors(scenario.leader_goal, tick_poses, slots, refs)
                  if "leader" in tick_poses else {})
        for i in here:
            robot = robot_ids[i]
            v, omega = commands[k, i]
            cmd = None if np.isnan(v) else (float(v), float(omega))
            builder.add(float(t), int(tick), robot, tick_poses[robot], cmd, errors.get(robot))
    return builder.table(metadata or {})


def run_metadata(table: RunTable) -> dict[str, str]:
    """The run's metadata as flat strings (a Parquet file's key-value metadata, a bag's
    ``custom_data``): the log's ``swarm`` record as ``swarm.<key>`` (run, seed, version,
    host, config_path, log_layout), the effective config's TOML as ``swarm.config``, and
    ``swarm.table_version``."""
    meta = {f"swarm.{k}": v for k, v in table.metadata.get("swarm", {}).items()}
    if "toml" in table.metadata.get("config", {}):
        meta["swarm.config"] = table.metadata["config"]["toml"]
    meta["swarm.table_version"] = str(TABLE_VERSION)
    return meta


def check_schema(log: RunLog) -> None:
    """ValueError unless the log's payloads are of the schema this swarm reads (its first
    clock's ``_v``): a log of a newer swarm is refused in one line, not half-read."""
    clock = log.topic("clock")
    first = next(log.messages([clock]), None) if clock else None
    if first is None:
        return
    try:
        version = msgpack.unpackb(first.data, raw=False, strict_map_key=False).get("_v")
    except (ValueError, msgpack.ExtraData, msgpack.FormatError, AttributeError):
        return  # not msgpack at all: the decoder names it
    if version != SCHEMA_VERSION:
        wrote = log.metadata().get("swarm", {}).get("version", "?")
        raise ValueError(f"{log.path}: its payloads are of schema {version} (swarm {wrote}); "
                         f"this swarm reads schema {SCHEMA_VERSION}: export it with a swarm "
                         "that reads it")


def _clocks(log: RunLog) -> Iterator[tuple[int, float, dict[str, tuple[float, float, float]]]]:
    """(tick, t s, every robot's pose) of each logged clock, in log order."""
    clock = log.topic("clock")
    for m in log.messages([clock] if clock else []):
        msg = m.msg
        yield (int(msg["tick"]), float(msg["t"]),
               {r: (p[0], p[1], p[2]) for r, p in msg["poses"].items()})


def _commands(log: RunLog) -> dict[tuple[str, int], tuple[float, float]]:
    """(robot, tick) -> (v m/s, ω rad/s) of every logged command, from either layout."""
    out: dict[tuple[str, int], tuple[float, float]] = {}
    for m in _command_messages(log):
        robot = m.topic.rsplit("/", 1)[1]
        msg = m.msg
        out[(robot, int(msg["tick"]))] = (msg["v_lin"], msg["omega"])
    batched = log.topic("cmds")  # a run logged per tick: a tick's commands at once
    for m in log.messages([batched] if batched else []):
        for robot, data in m.msg["cmds"]:
            cmd = decode(data)
            out[(robot, int(cmd["tick"]))] = (cmd["v_lin"], cmd["omega"])
    return out


def _command_messages(log: RunLog) -> Iterator[LogMessage]:
    for c in log.channels():
        if c.topic.startswith("swarm/") and "/cmd/" in c.topic:
            yield from log.messages([c.topic])


class _Builder:
    """Columns as Python lists while the log is read, numpy arrays at the end."""

    def __init__(self) -> None:
        self.codes: dict[str, int] = {}
        self.cols: dict[str, list[float]] = {k: [] for k in (
            "t", "x", "y", "theta", "v", "omega", "distance_error_m", "angle_error_rad")}
        self.ticks: list[int] = []
        self.robot_codes: list[int] = []
        self.has_cmd: list[bool] = []
        self.has_error: list[bool] = []

    def add(self, t: float, tick: int, robot: str, pose: tuple[float, float, float],
            cmd: tuple[float, float] | None, error: tuple[float, float] | None) -> None:
        c = self.cols
        c["t"].append(t)
        self.ticks.append(tick)
        self.robot_codes.append(self.codes.setdefault(robot, len(self.codes)))
        c["x"].append(pose[0])
        c["y"].append(pose[1])
        c["theta"].append(pose[2])
        v, omega = cmd if cmd is not None else (np.nan, np.nan)
        c["v"].append(v)
        c["omega"].append(omega)
        self.has_cmd.append(cmd is not None)
        dist, ang = error if error is not None else (np.nan, np.nan)
        c["distance_error_m"].append(dist)
        c["angle_error_rad"].append(ang)
        self.has_error.append(error is not None)

    def table(self, metadata: dict[str, dict[str, str]]) -> RunTable:
        f = {k: np.array(v, dtype=np.float64) for k, v in self.cols.items()}
        return RunTable(
            t=f["t"], tick=np.array(self.ticks, dtype=np.int64),
            robot_code=np.array(self.robot_codes, dtype=np.int32), robots=tuple(self.codes),
            x=f["x"], y=f["y"], theta=f["theta"], v=f["v"], omega=f["omega"],
            has_cmd=np.array(self.has_cmd, dtype=np.bool_),
            distance_error_m=f["distance_error_m"], angle_error_rad=f["angle_error_rad"],
            has_error=np.array(self.has_error, dtype=np.bool_), metadata=metadata)
