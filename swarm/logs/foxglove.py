"""Channels that Foxglove decodes: JSON messages with the well-known schema names.

Foxglove's 3D panel recognises ``foxglove.PoseInFrame``, ``foxglove.PosesInFrame``,
``foxglove.SceneUpdate`` and ``foxglove.Log`` by schema name (encoding
``jsonschema``, messages ``json``). The JSON schemas below are written from the
field lists of those messages (timestamps as {sec, nsec}, quaternions with w);
the tests check every message we write against them and, independently,
against the typed messages of Foxglove's own SDK (``foxglove-sdk``).

``swarm.RobotErrors`` is ours: the paper's two error metrics of one robot at one
tick, flat numbers that Foxglove's Plot panel takes by path
(``/swarm/errors/f1.distance_error_m``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

FRAME = "world"

_NUM = {"type": "number"}
_TIME = {"type": "object", "required": ["sec", "nsec"], "additionalProperties": False,
         "properties": {"sec": {"type": "integer", "minimum": 0},
                        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}}
_VEC3 = {"type": "object", "required": ["x", "y", "z"], "additionalProperties": False,
         "properties": {"x": _NUM, "y": _NUM, "z": _NUM}}
_QUAT = {"type": "object", "required": ["x", "y", "z", "w"], "additionalProperties": False,
         "properties": {"x": _NUM, "y": _NUM, "z": _NUM, "w": _NUM}}
_POSE = {"type": "object", "required": ["position", "orientation"],
         "additionalProperties": False, "properties": {"position": _VEC3, "orientation": _QUAT}}
_COLOR = {"type": "object", "required": ["r", "g", "b", "a"], "additionalProperties": False,
          "properties": {"r": _NUM, "g": _NUM, "b": _NUM, "a": _NUM}}
_PRIMITIVE = {"type": "object", "required": ["pose", "size", "color"],
              "additionalProperties": False,
              "properties": {"pose": _POSE, "size": _VEC3, "color": _COLOR}}

SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.PoseInFrame": {
        "title": "foxglove.PoseInFrame", "type": "object",
        "required": ["timestamp", "frame_id", "pose"], "additionalProperties": False,
        "properties": {"timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE}},
    "foxglove.PosesInFrame": {
        "title": "foxglove.PosesInFrame", "type": "object",
        "required": ["timestamp", "frame_id", "poses"], "additionalProperties": False,
        "properties": {"timestamp": _TIME, "frame_id": {"type": "string"},
                       "poses": {"type": "array", "items": _POSE}}},
    "foxglove.SceneUpdate": {
        "title": "foxglove.SceneUpdate", "type": "object",
        "required": ["deletions", "entities"], "additionalProperties": False,
        "properties": {
            "deletions": {"type": "array"},
            "entities": {"type": "array", "items": {
                "type": "object", "additionalProperties": False,
                "required": ["timestamp", "frame_id", "id", "frame_locked", "cubes",
                             "spheres", "cylinders"],
                "properties": {
                    "timestamp": _TIME, "frame_id": {"type": "string"},
                    "id": {"type": "string"}, "frame_locked": {"type": "boolean"},
                    "cubes": {"type": "array", "items": _PRIMITIVE},
                    "spheres": {"type": "array", "items": _PRIMITIVE},
                    "cylinders": {"type": "array", "items": {
                        "type": "object", "additionalProperties": False,
                        "required": ["pose", "size", "bottom_scale", "top_scale", "color"],
                        "properties": {"pose": _POSE, "size": _VEC3, "bottom_scale": _NUM,
                                       "top_scale": _NUM, "color": _COLOR}}}}}}}},
    "foxglove.Log": {
        "title": "foxglove.Log", "type": "object",
        "required": ["timestamp", "level", "message", "name", "file", "line"],
        "additionalProperties": False,
        "properties": {"timestamp": _TIME, "level": {"type": "integer", "enum": [0, 1, 2, 3, 4, 5]},
                       "message": {"type": "string"}, "name": {"type": "string"},
                       "file": {"type": "string"}, "line": {"type": "integer", "minimum": 0}}},
    "swarm.RobotErrors": {
        "title": "swarm.RobotErrors", "type": "object",
        "description": "The paper's errors of one robot: a follower's to its formation slot "
                       "(distance | |P_L - P_F| - d |, angle |phi_measured - phi|), the "
                       "leader's to its goal pose",
        "required": ["timestamp", "robot", "distance_error_m", "angle_error_rad"],
        "additionalProperties": False,
        "properties": {"timestamp": _TIME, "robot": {"type": "string"},
                       "distance_error_m": _NUM, "angle_error_rad": _NUM}},
}

LOG_INFO, LOG_WARNING, LOG_ERROR = 2, 3, 4


def stamp(t: float) -> dict[str, int]:
    ns = max(0, round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def pose(x: float, y: float, theta: float = 0.0, z: float = 0.0) -> dict[str, Any]:
    """A pose in the plane: a rotation about z by theta (w = 1 for none)."""
    return {"position": {"x": x, "y": y, "z": z},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2),
                            "w": math.cos(theta / 2)}}


def pose_in_frame(t: float, x: float, y: float, theta: float) -> dict[str, Any]:
    return {"timestamp": stamp(t), "frame_id": FRAME, "pose": pose(x, y, theta)}


_POSE_IN_FRAME_JSON = (
    '{"timestamp":{"sec":%d,"nsec":%d},"frame_id":"' + FRAME + '","pose":{"position":'
    '{"x":%r,"y":%r,"z":0.0},"orientation":{"x":0.0,"y":0.0,"z":%r,"w":%r}}}')


def pose_in_frame_json(t: float, x: float, y: float, theta: float) -> bytes:
    """``dumps(pose_in_frame(t, x, y, theta))``, byte for byte, at a third of the cost:
    the recorder writes one a robot a tick. A float's ``repr`` is what :mod:`json`
    writes for it; anything else (an int, a non-finite value) takes :func:`dumps`."""
    qz, qw = math.sin(theta / 2), math.cos(theta / 2)
    if (type(x) is float and type(y) is float and type(qz) is float
            and math.isfinite(x + y + qz + qw)):
        ns = max(0, round(t * 1e9))
        return (_POSE_IN_FRAME_JSON % (ns // 1_000_000_000, ns % 1_000_000_000, x, y, qz, qw)
                ).encode()
    return dumps(pose_in_frame(t, x, y, theta))


def poses_in_frame(t: float, points: list[list[float]]) -> dict[str, Any]:
    return {"timestamp": stamp(t), "frame_id": FRAME,
            "poses": [pose(p[0], p[1]) for p in points]}


def _color(r: float, g: float, b: float, a: float = 1.0) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def _entity(t: float, eid: str, **shapes: list[Any]) -> dict[str, Any]:
    return {"timestamp": stamp(t), "frame_id": FRAME, "id": eid, "frame_locked": False,
            "cubes": shapes.get("cubes", []), "spheres": shapes.get("spheres", []),
            "cylinders": shapes.get("cylinders", [])}


def scene_update(t: float, obstacles: list[list[float]], robots: dict[str, list[float]],
                 slots: dict[str, tuple[float, float]], radius: float) -> dict[str, Any]:
    """Obstacle cells (grey cubes), robots (red leader, yellow followers, as in the
    paper's figures) and formation slots (small translucent spheres)."""
    cubes = [{"pose": pose(o[0], o[1], 0.0, 0.25), "size": {"x": 1.0, "y": 1.0, "z": 0.5},
              "color": _color(0.45, 0.45, 0.45)} for o in obstacles]
    cylinders = [{"pose": pose(p[0], p[1], p[2], 0.1),
                  "size": {"x": 2 * radius, "y": 2 * radius, "z": 0.2},
                  "bottom_scale": 1.0, "top_scale": 1.0,
                  "color": _color(0.85, 0.1, 0.1) if r == "leader" else _color(0.95, 0.8, 0.1)}
                 for r, p in robots.items()]
    spheres = [{"pose": pose(x, y, 0.0, 0.05), "size": {"x": 0.15, "y": 0.15, "z": 0.15},
                "color": _color(0.2, 0.6, 1.0, 0.6)} for x, y in slots.values()]
    return {"deletions": [], "entities": [_entity(t, "obstacles", cubes=cubes),
                                          _entity(t, "robots", cylinders=cylinders),
                                          _entity(t, "slots", spheres=spheres)]}


def _pose_json(x: float, y: float, theta: float, z: float) -> str | None:
    """``pose(x, y, theta, z)`` as :func:`dumps` writes it, or None if a value is not a
    finite float (then :func:`dumps` it)."""
    qz, qw = math.sin(theta / 2), math.cos(theta / 2)
    if type(x) is float and type(y) is float and math.isfinite(x + y + qz + qw):
        return _POSE_JSON % (x, y, z, qz, qw)
    return None


_POSE_JSON = ('{"position":{"x":%r,"y":%r,"z":%r},'
              '"orientation":{"x":0.0,"y":0.0,"z":%r,"w":%r}}')


def _shapes_json(shapes: list[tuple[tuple[float, float, float, float], str]]) -> str:
    """A list of shapes, each ``(x, y, theta, z)`` and the JSON of the rest of it (after
    its pose), as :func:`dumps` writes ``[{"pose": pose(...), ...}, ...]``."""
    out = []
    for (x, y, theta, z), rest in shapes:
        body = _pose_json(x, y, theta, z)
        if body is None:
            body = json.dumps(pose(x, y, theta, z), separators=(",", ":"))
        out.append('{"pose":' + body + rest)
    return "[" + ",".join(out) + "]"


def _rest_json(shape: dict[str, Any]) -> str:
    """The JSON of a shape without its (leading) pose: ``,"size":…}``."""
    return "," + dumps(shape).decode()[1:]


def scene_update_json(t: float, obstacles: list[list[float]],
                      robots: Mapping[str, Sequence[float]],
                      slots: dict[str, tuple[float, float]], radius: float) -> bytes:
    """``dumps(scene_update(...))``, byte for byte, without building a dict per shape:
    at 1,000 robots the scene was an eighth of a logged tick. Each shape's JSON is
    its pose's (a float's ``repr`` is what :mod:`json` writes; anything else goes
    through :func:`dumps`) and the same constant rest."""
    cube = _rest_json({"size": {"x": 1.0, "y": 1.0, "z": 0.5},
                       "color": _color(0.45, 0.45, 0.45)})
    size = {"x": 2 * radius, "y": 2 * radius, "z": 0.2}
    leader, follower = (_rest_json({"size": size, "bottom_scale": 1.0, "top_scale": 1.0,
                                    "color": _color(*rgb)})
                        for rgb in ((0.85, 0.1, 0.1), (0.95, 0.8, 0.1)))
    sphere = _rest_json({"size": {"x": 0.15, "y": 0.15, "z": 0.15},
                         "color": _color(0.2, 0.6, 1.0, 0.6)})
    lists = {
        "cubes": _shapes_json([((o[0], o[1], 0.0, 0.25), cube) for o in obstacles]),
        "cylinders": _shapes_json([((p[0], p[1], p[2], 0.1), leader if r == "leader"
                                    else follower) for r, p in robots.items()]),
        "spheres": _shapes_json([((x, y, 0.0, 0.05), sphere) for x, y in slots.values()]),
    }
    skeleton = {"deletions": [], "entities": [
        _entity(t, "obstacles", cubes=["cubes"]), _entity(t, "robots", cylinders=["cylinders"]),
        _entity(t, "slots", spheres=["spheres"])]}
    text = dumps(skeleton).decode()
    for name, body in lists.items():  # each placeholder is there once, as ["name"]
        text = text.replace(f'"{name}":["{name}"]', f'"{name}":{body}', 1)
    return text.encode()


def log(t: float, level: int, message: str, name: str = "world") -> dict[str, Any]:
    return {"timestamp": stamp(t), "level": level, "message": message, "name": name,
            "file": "", "line": 0}


def robot_errors(t: float, robot: str, distance_m: float, angle_rad: float) -> dict[str, Any]:
    return {"timestamp": stamp(t), "robot": robot, "distance_error_m": distance_m,
            "angle_error_rad": angle_rad}


def dumps(msg: dict[str, Any]) -> bytes:
    return json.dumps(msg, separators=(",", ":")).encode()
