"""Bus messages as Foxglove sees them: one conversion for the run log and the live server.

:class:`FoxgloveMirror` turns one validated bus message of a run into the
Foxglove messages derived from it, as ``(topic, schema name, JSON bytes)``:

- ``pose/<robot>`` -> ``/foxglove/pose/<robot>`` (``foxglove.PoseInFrame``; in a run
  of at most :data:`PER_ROBOT_CHANNELS_MAX` robots)
- ``path/<robot>`` -> ``/foxglove/path`` (``foxglove.PosesInFrame``)
- ``clock`` of every ``scene_every``-th tick -> ``/foxglove/scene``
  (``foxglove.SceneUpdate``: obstacles, robots, formation slots)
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
#: channel per robot (``/foxglove/pose/<robot>``, ``/swarm/errors/<robot>``, and
#: the log's ``pose/<robot>``, ``cmd/<robot>``); a larger swarm is seen in the
#: scene, which carries every robot. At 1,000 robots the per-robot Foxglove
#: channels were about 40 % of the log's bytes (docs/benchmarks.md) and no one
#: plots a thousand curves.
PER_ROBOT_CHANNELS_MAX = PER_ROBOT_LOG_MAX


def logged_per_robot(cfg: Config) -> bool:
    """Whether a run of ``cfg`` is logged per robot (else per tick: ``[log]``)."""
    return 1 + len(cfg.followers) + len(cfg.events) <= cfg.log.per_robot_max


class FoxgloveMirror:
    """The Foxglove messages of a run's bus messages; keeps the formation's slots
    (a ``join`` event adds one) for the scene and the errors."""

    def __init__(self, cfg: Config, scene_every: int = 10) -> None:
        sc = to_scenario(cfg)
        self.obstacles = [list(o) for o in cfg.world.obstacles]
        self.radius = cfg.world.robot_radius
        self.goal = sc.leader_goal
        self.slots: dict[str, tuple[float, float]] = sc.slot_map(joins=False)
        self.references = sc.reference_map()  # a joiner's by hand: the leader
        self.scene_every = scene_every
        self.per_robot = logged_per_robot(cfg)

    @classmethod
    def from_text(cls, config_text: str, scene_every: int = 10) -> FoxgloveMirror:
        """From the run's effective config (TOML)."""
        return cls(parse_config(tomllib.loads(config_text), "the run's config",
                    laws=False), scene_every)

    def shows(self, leaf: Sequence[str]) -> bool:
        """Whether a message of this key (after the run prefix) may give a Foxglove
        message (:meth:`convert`) or a live error (:meth:`errors`)."""
        kind = leaf[0] if leaf else ""
        return kind in ("path", "clock", "event") or (kind == "pose" and self.per_robot)

    def convert(self, leaf: Sequence[str], t: float, msg: Mapping[str, Any]) -> list[Fox]:
        """The log's Foxglove messages of one bus message (``leaf``: its key after the
        run prefix, e.g. ``['pose', 'f1']``); none for a shape it does not know."""
        try:
            return self._convert(leaf, t, msg)
        except (KeyError, TypeError, ValueError, IndexError):
            return []

    def _convert(self, leaf: Sequence[str], t: float, msg: Mapping[str, Any]) -> list[Fox]:
        kind = leaf[0]
        if kind == "pose":
            if not self.per_robot:
                return []
            return [(f"/foxglove/pose/{leaf[1]}", "foxglove.PoseInFrame",
                     fg.pose_in_frame_json(t, msg["x"], msg["y"], msg["theta"]))]
        if kind == "path":
            return [("/foxglove/path", "foxglove.PosesInFrame",
                     fg.dumps(fg.poses_in_frame(t, msg["points"])))]
        if kind == "clock" and int(msg["tick"]) % self.scene_every == 0:
            poses = msg["poses"]
            refs = {r: poses.get(self.references.get(r, "leader")) for r in self.slots}
            slots = {r: formation_slot(tuple(refs[r]), d, phi)
                     for r, (d, phi) in self.slots.items() if refs[r] is not None}
            return [("/foxglove/scene", "foxglove.SceneUpdate",
                     fg.scene_update_json(t, self.obstacles, poses, slots, self.radius))]
        if kind == "event":
            if leaf[1] == "join":
                self.slots[msg["robot"]] = (float(msg["d"]), float(msg["phi"]))
            level = fg.LOG_WARNING if leaf[1] in WARNING_EVENTS else fg.LOG_INFO
            text = leaf[1] + " " + " ".join(f"{k}={v}" for k, v in msg.items()
                                            if k not in ("_v", "t", "poses", "slots"))
            return [("/foxglove/log", "foxglove.Log", fg.dumps(fg.log(t, level, text[:2000])))]
        return []

    def poses_of_clock(self, t: float, msg: dict[str, Any]) -> list[Fox]:
        """From a clock: every robot's ``/foxglove/pose/<robot>``, the bytes its
        ``pose/<robot>`` message of the same tick gives (world puts the same pose in
        both), for a reader that takes one message a tick instead of N + 1."""
        try:
            return [fox for r, p in msg["poses"].items()
                    for fox in self._convert(["pose", r], t,
                                             {"x": p[0], "y": p[1], "theta": p[2]})]
        except (KeyError, TypeError, ValueError, IndexError, AttributeError):
            return []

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
