"""Bus messages as Foxglove sees them: one conversion for the run log and the live server.

:class:`FoxgloveMirror` turns one validated bus message of a run into the
Foxglove messages derived from it, as ``(topic, schema name, JSON bytes)``:

- ``clock`` -> every robot's ``/foxglove/pose/<robot>`` (``foxglove.PoseInFrame``; in a
  run of at most ``[log] per_robot_max`` robots), and, every ``scene_every``-th tick,
  ``/foxglove/scene`` (``foxglove.SceneUpdate``: obstacles, robots, formation slots)
- ``path/<robot>`` -> ``/foxglove/path`` (``foxglove.PosesInFrame``)
- ``event/<kind>`` -> ``/foxglove/log`` (``foxglove.Log``; a ``join`` also adds
  the joiner's slot to the scene)

The recorder writes these beside the raw channels (:class:`swarm.logs.writer.Recording`);
the live server (:mod:`swarm.logs.live`) serves the same bytes and, from every
clock, :meth:`FoxgloveMirror.errors`: ``/swarm/errors/<robot>``
(``swarm.RobotErrors``, the paper's metrics as plottable numbers). Those stay out
of the log, whose channels the log tools and their tests pin.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from typing import Any

from swarm.config import PER_ROBOT_LOG_MAX, Config, parse_config, to_scenario
from swarm.logs import foxglove as fg
from swarm.model.formation import formation_slot, robot_errors

#: One Foxglove message: (topic, schema name, JSON payload).
Fox = tuple[str, str, bytes]
#: Events shown as warnings in Foxglove's Log panel (the others as info).
WARNING_EVENTS = ("collision", "leave", "leader_lost", "stale", "stalled", "refused")
ERRORS_TOPIC = "/swarm/errors/"
#: The default of ``[log] per_robot_max``: up to how many robots a run gets a
#: Foxglove channel per robot (``/foxglove/pose/<robot>``, ``/swarm/errors/<robot>``);
#: a larger swarm is seen in the scene, which carries every robot. At 1,000 robots
#: the per-robot Foxglove channels were about 40 % of the log's bytes
#: (docs/benchmarks.md) and no one plots a thousand curves.
PER_ROBOT_CHANNELS_MAX = PER_ROBOT_LOG_MAX
#: Every how many ticks the scene comes: in a run with channels per robot, and in a
#: larger one, whose scene (a cylinder and a slot a robot) is then the largest
#: Foxglove message: at 1,000 robots 490 KB of JSON, 6 KB of a compressed tick at
#: every 10th tick, 3 KB at every 20th (zstd, the grid scenario).
SCENE_EVERY, SCENE_EVERY_LARGE = 10, 20


def per_robot_channels(cfg: Config) -> bool:
    """Whether a run of ``cfg`` gets Foxglove channels per robot (``[log] per_robot_max``:
    the leader, the followers and the scheduled joins, counted from the config)."""
    return 1 + len(cfg.followers) + len(cfg.events) <= cfg.log.per_robot_max


class FoxgloveMirror:
    """The Foxglove messages of a run's bus messages; keeps the formation's slots
    (a ``join`` event adds one) for the scene and the errors."""

    def __init__(self, cfg: Config, scene_every: int | None = None) -> None:
        sc = to_scenario(cfg)
        self.obstacles = [list(o) for o in cfg.world.obstacles]
        self.radius = cfg.world.robot_radius
        self.goal = sc.leader_goal
        self.slots: dict[str, tuple[float, float]] = sc.slot_map(joins=False)
        self.references = sc.reference_map()  # a joiner's by hand: the leader
        self.per_robot = per_robot_channels(cfg)
        self.scene_every = scene_every if scene_every is not None else (
            SCENE_EVERY if self.per_robot else SCENE_EVERY_LARGE)

    @classmethod
    def from_text(cls, config_text: str, scene_every: int | None = None) -> FoxgloveMirror:
        """From the run's effective config (TOML)."""
        return cls(parse_config(tomllib.loads(config_text), "the run's config",
                    laws=False), scene_every)

    def shows(self, leaf: Sequence[str]) -> bool:
        """Whether a message of this key (after the run prefix) may give a Foxglove
        message (:meth:`convert`) or a live error (:meth:`errors`)."""
        return bool(leaf) and leaf[0] in ("path", "clock", "event")

    def convert(self, leaf: Sequence[str], t: float, msg: Mapping[str, Any]) -> list[Fox]:
        """The log's Foxglove messages of one bus message (``leaf``: its key after the
        run prefix, e.g. ``['path', 'leader']``); none for a shape it does not know."""
        try:
            return self._convert(leaf, t, msg)
        except (KeyError, TypeError, ValueError, IndexError, AttributeError):
            return []

    def _convert(self, leaf: Sequence[str], t: float, msg: Mapping[str, Any]) -> list[Fox]:
        kind = leaf[0]
        if kind == "path":
            return [("/foxglove/path", "foxglove.PosesInFrame",
                     fg.dumps(fg.poses_in_frame(t, msg["points"])))]
        if kind == "clock":
            return self._poses(t, msg["poses"]) + self._scene(int(msg["tick"]), t, msg["poses"])
        if kind == "event":
            if leaf[1] == "join":
                self.slots[msg["robot"]] = (float(msg["d"]), float(msg["phi"]))
            level = fg.LOG_WARNING if leaf[1] in WARNING_EVENTS else fg.LOG_INFO
            text = leaf[1] + " " + " ".join(f"{k}={v}" for k, v in msg.items()
                                            if k not in ("_v", "t", "poses", "slots"))
            return [("/foxglove/log", "foxglove.Log", fg.dumps(fg.log(t, level, text[:2000])))]
        return []

    def _poses(self, t: float, poses: Mapping[str, Sequence[float]]) -> list[Fox]:
        """Every robot's ``/foxglove/pose/<robot>`` (in a run with channels per robot)."""
        if not self.per_robot:
            return []
        return [(f"/foxglove/pose/{r}", "foxglove.PoseInFrame",
                 fg.pose_in_frame_json(t, p[0], p[1], p[2])) for r, p in poses.items()]

    def _scene(self, tick: int, t: float, poses: Mapping[str, Sequence[float]]) -> list[Fox]:
        """The scene, on every ``scene_every``-th tick."""
        if tick % self.scene_every:
            return []
        refs = {r: poses.get(self.references.get(r, "leader")) for r in self.slots}
        slots = {r: formation_slot((ref[0], ref[1], ref[2]), d, phi)
                 for r, (d, phi) in self.slots.items() if (ref := refs[r]) is not None}
        return [("/foxglove/scene", "foxglove.SceneUpdate",
                 fg.scene_update_json(t, self.obstacles, poses, slots, self.radius))]

    def errors(self, leaf: Sequence[str], t: float, msg: Mapping[str, Any]) -> list[Fox]:
        """From a clock: every robot's (distance m, angle rad) error, one message per
        robot on ``/swarm/errors/<robot>`` (a non-finite value is left out: JSON has none)."""
        if len(leaf) != 1 or leaf[0] != "clock" or not self.per_robot:
            return []
        try:
            poses = {r: (p[0], p[1], p[2]) for r, p in msg["poses"].items()}
            if "leader" not in poses:
                return []
            errs = robot_errors(self.goal, poses, self.slots, self.references)
        except (KeyError, TypeError, ValueError, IndexError):
            return []
        return [(ERRORS_TOPIC + r, "swarm.RobotErrors", fg.dumps(fg.robot_errors(t, r, d, a)))
                for r, (d, a) in errs.items() if math.isfinite(d) and math.isfinite(a)]
