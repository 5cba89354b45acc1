"""``swarm log export FILE --format ros2 -o DIR``: the run as a ROS 2 bag (rosbag2, MCAP).

A rosbag2 folder (``metadata.yaml`` and one MCAP storage file, as ``ros2 bag
record -s mcap`` makes) of standard messages, CDR-encoded, their definitions
those of ROS 2 Humble (the same on the wire in Jazzy and Kilted):

- ``/<robot>/pose`` ``geometry_msgs/msg/PoseStamped``: every tick's pose, in ``world``;
- ``/<robot>/cmd_vel`` ``geometry_msgs/msg/Twist``: the command its controller sent
  for the tick (``linear.x`` m/s, ``angular.z`` rad/s), where one was logged;
- ``/tf`` ``tf2_msgs/msg/TFMessage``: once a tick, ``world`` -> ``<robot>/base_link``
  for every robot;
- ``/<robot>/plan`` ``nav_msgs/msg/Path``: the planner's A* waypoints, once;
- ``/obstacles`` ``visualization_msgs/msg/MarkerArray``: one 1 m cube per obstacle
  cell, once, at the start.

The plan and the obstacles are offered *transient local* (latched): a subscriber
that comes late during ``ros2 bag play`` still gets them. Time is simulated time:
every header's stamp and every message's bag time is the tick's ``t`` in
nanoseconds (so the bag starts at the epoch; play it with ``--clock`` and give
its subscribers ``use_sim_time``). The run's identity and config are the bag's
``custom_data`` (``swarm.run``, ``swarm.seed``, ``swarm.config``, …).

A robot id that starts with a digit is no ROS 2 name token: its topics and
frames go under ``robot_<id>`` instead. The rows are :func:`.table.run_table`'s,
so the bag holds what the CSV and the Parquet file hold.

Written with ``rosbags`` (the ``ros2`` extra): it writes the rosbag2 folder and
its ``metadata.yaml`` itself and carries the message types, where
``mcap-ros2-support`` writes a bare MCAP and wants every definition's text.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from swarm.files import write_folder_atomic
from swarm.logs.export.table import RunTable, run_metadata, run_table
from swarm.logs.reader import RunLog

FRAME = "world"
TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
POSE, TWIST, PATH = "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/Twist", \
    "nav_msgs/msg/Path"
TF, MARKERS = "tf2_msgs/msg/TFMessage", "visualization_msgs/msg/MarkerArray"
#: What a bag folder holds (``--force`` replaces no other folder).
BAG_FILES = ("metadata.yaml", "*.mcap", "*.db3", "*.mcap.zstd", "*.db3.zstd")
_ZERO = QosTime(0, 0)  # unspecified: the middleware's default
LATCHED = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
              _ZERO, _ZERO, QosLiveliness.AUTOMATIC, _ZERO, False)
T = TYPESTORE.types
MARKER_CUBE, MARKER_ADD = 1, 0  # visualization_msgs/msg/Marker's CUBE and ADD


def export_ros2(path: Path, out: Path, force: bool = False) -> tuple[Path, int]:
    """Write the bag folder ``out`` (complete, or not at all); (its path, messages).
    An existing ``out`` is replaced only with ``force``, and only if it is a bag."""
    check_out(path, out, force)
    table = run_table(path)
    with RunLog(path) as log:
        cfg = log.config()
        obstacles = [(float(o[0]), float(o[1])) for o in cfg.world.obstacles] if cfg else []
        plans = [(m.topic.rsplit("/", 1)[1], m.log_time_ns, m.msg["points"])
                 for m in log.messages(pattern="swarm/*/path/*")]
    names = ros_names(table.robots + tuple(robot for robot, _, _ in plans))
    count = 0

    def write(folder: Path) -> None:
        nonlocal count
        with Writer(folder, version=8, storage_plugin=StoragePlugin.MCAP) as bag:
            for key, value in run_metadata(table).items():
                bag.set_custom_data(key, value)
            count = _BagWriter(bag, names).write_all(table, obstacles, plans)

    write_folder_atomic(out, write, replace=force)
    return out, count


def check_out(log: Path, out: Path, force: bool) -> None:
    """ValueError (one line, naming ``-o``) unless the bag may be written at ``out``."""
    if out.resolve() == log.resolve():
        raise ValueError(f"-o: {out} is the log itself; give a folder")
    if out.exists() and not out.is_dir():
        raise ValueError(f"-o: {out} is a file, not a folder")
    if not out.exists():
        return
    if log.resolve().is_relative_to(out.resolve()):
        raise ValueError(f"-o: {out} holds the log itself; give another folder")
    if not force:
        raise ValueError(f"-o: {out} exists; --force replaces it")
    foreign = sorted(p.name for p in out.iterdir()
                     if p.is_dir() or not any(p.match(g) for g in BAG_FILES))
    if foreign:
        raise ValueError(f"-o: {out} is not a ROS 2 bag folder (it holds {foreign[0]!r}); "
                         "--force replaces only a bag")


def ros_names(robots: Sequence[str]) -> dict[str, str]:
    """Each robot's ROS 2 name (its topics' namespace, its frame's prefix): its id, or
    ``robot_<id>`` for an id that starts with a digit (no ROS 2 name token does)."""
    names: dict[str, str] = {}
    for robot in robots:
        names[robot] = f"robot_{robot}" if robot[:1].isdigit() else robot
    seen: dict[str, str] = {}
    for robot, name in names.items():
        if seen.setdefault(name, robot) != robot:
            raise ValueError(f"robots {seen[name]!r} and {robot!r} would both be /{name} "
                             "in ROS 2; rename one of them")
    return names


def stamp(t_ns: int) -> Any:
    """A ``builtin_interfaces/msg/Time`` of ``t_ns`` nanoseconds."""
    return T["builtin_interfaces/msg/Time"](sec=t_ns // 1_000_000_000,
                                            nanosec=t_ns % 1_000_000_000)


def header(t_ns: int, frame: str = FRAME) -> Any:
    return T["std_msgs/msg/Header"](stamp=stamp(t_ns), frame_id=frame)


def pose(x: float, y: float, qz: float = 0.0, qw: float = 1.0, z: float = 0.0) -> Any:
    """A ``geometry_msgs/msg/Pose`` in the plane: a rotation about z (qz = sin θ/2,
    qw = cos θ/2)."""
    return T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=x, y=y, z=z),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=qz, w=qw))


def obstacle_markers(t_ns: int, cells: Sequence[tuple[float, float]]) -> Any:
    """One grey 1 m cube per obstacle cell (centred on it, standing on z = 0)."""
    M = T["visualization_msgs/msg/Marker"]
    return T[MARKERS](markers=[M(
        header=header(t_ns), ns="obstacles", id=i, type=MARKER_CUBE, action=MARKER_ADD,
        pose=pose(x, y, z=0.5), scale=T["geometry_msgs/msg/Vector3"](x=1.0, y=1.0, z=1.0),
        color=T["std_msgs/msg/ColorRGBA"](r=0.45, g=0.45, b=0.45, a=1.0),
        lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0), frame_locked=False,
        points=[], colors=[], texture_resource="",
        texture=T["sensor_msgs/msg/CompressedImage"](header=header(0, ""), format="",
                                                     data=np.zeros(0, np.uint8)),
        uv_coordinates=[], text="", mesh_resource="",
        mesh_file=T["visualization_msgs/msg/MeshFile"](filename="",
                                                       data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False) for i, (x, y) in enumerate(cells)])


def plan_path(t_ns: int, points: Sequence[Sequence[float]]) -> Any:
    """The A* waypoints as a ``nav_msgs/msg/Path`` (no heading: identity orientations)."""
    return T[PATH](header=header(t_ns), poses=[
        T[POSE](header=header(t_ns), pose=pose(float(p[0]), float(p[1]))) for p in points])


class _BagWriter:
    """The messages of one bag, in time order, each topic's connection made on its
    first message."""

    def __init__(self, bag: Writer, names: dict[str, str]) -> None:
        self.bag, self.names = bag, names
        self.connections: dict[str, Connection] = {}
        self.count = 0

    def put(self, topic: str, msgtype: str, t_ns: int, msg: Any,
            qos: Sequence[Qos] = ()) -> None:
        conn = self.connections.get(topic)
        if conn is None:
            conn = self.connections[topic] = self.bag.add_connection(
                topic, msgtype, typestore=TYPESTORE, offered_qos_profiles=qos)
        self.bag.write(conn, t_ns, TYPESTORE.serialize_cdr(msg, msgtype))
        self.count += 1

    def write_all(self, table: RunTable, obstacles: Sequence[tuple[float, float]],
                  plans: Sequence[tuple[str, int, Sequence[Sequence[float]]]]) -> int:
        start_ns = _ns(float(table.t[0])) if table.rows else 0
        self.put("/obstacles", MARKERS, start_ns, obstacle_markers(start_ns, obstacles),
                 [LATCHED])
        for robot, t_ns, points in plans:
            self.put(f"/{self.names[robot]}/plan", PATH, t_ns, plan_path(t_ns, points),
                     [LATCHED])
        for rows in _ticks(table):
            self._tick(table, rows)
        return self.count

    def _tick(self, table: RunTable, rows: slice) -> None:
        """The tick's TF, then every robot's pose and command."""
        t_ns = _ns(float(table.t[rows.start]))
        theta = table.theta[rows]
        qz, qw = np.sin(theta / 2).tolist(), np.cos(theta / 2).tolist()
        frames = [self.names[table.robots[c]] for c in table.robot_code[rows].tolist()]
        xs, ys = table.x[rows].tolist(), table.y[rows].tolist()
        self.put("/tf", TF, t_ns, T[TF](transforms=[
            T["geometry_msgs/msg/TransformStamped"](
                header=header(t_ns), child_frame_id=f"{name}/base_link",
                transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0),
                    rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=z, w=w)))
            for name, x, y, z, w in zip(frames, xs, ys, qz, qw, strict=True)]))
        vs, omegas = table.v[rows].tolist(), table.omega[rows].tolist()
        for i, name in enumerate(frames):
            self.put(f"/{name}/pose", POSE, t_ns,
                     T[POSE](header=header(t_ns), pose=pose(xs[i], ys[i], qz[i], qw[i])))
            if table.has_cmd[rows.start + i]:
                self.put(f"/{name}/cmd_vel", TWIST, t_ns, _twist(vs[i], omegas[i]))


def _twist(v_mps: float, omega_radps: float) -> Any:
    V = T["geometry_msgs/msg/Vector3"]
    return T[TWIST](linear=V(x=v_mps, y=0.0, z=0.0), angular=V(x=0.0, y=0.0, z=omega_radps))


def _ticks(table: RunTable) -> Iterator[slice]:
    """The rows of each tick (a run of equal ticks: the table is in tick order)."""
    bounds = [0, *(np.flatnonzero(np.diff(table.tick)) + 1).tolist(), table.rows]
    for a, b in itertools.pairwise(bounds):
        if b > a:
            yield slice(a, b)


def _ns(t_s: float) -> int:
    """Simulated seconds as the log's integer nanoseconds (``round(t * 1e9)``)."""
    return round(t_s * 1e9) if math.isfinite(t_s) else 0
