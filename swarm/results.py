"""``result.json``: the outcome of a run, and the paper-vs-swarm comparison."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

from swarm.config import Config
from swarm.model.formation import follower_errors, leader_errors
from swarm.model.kinematics import Pose

#: What the model issue holds every robot to (the paper claims 0.1 / 0.1).
ACCURACY_M = 0.02
ACCURACY_RAD = 0.02


def robot_errors(cfg: Config, poses: dict[str, Pose],
                 slots: dict[str, tuple[float, float]] | None = None
                 ) -> dict[str, tuple[float, float]]:
    """The paper's error metrics for every robot present in ``poses``.

    A follower's slot comes from ``slots`` (world's, which knows joiners) or the config.
    """
    leader = poses["leader"]
    out = {"leader": leader_errors(leader, tuple(cfg.leader.goal))}  # type: ignore[arg-type]
    for rid, pose in poses.items():
        if rid == "leader":
            continue
        slot = (slots or {}).get(rid) or cfg.slot_of(rid)
        if slot is not None:
            out[rid] = follower_errors(leader, pose, slot[0], slot[1])
    return out


def paper_errors(cfg: Config) -> dict[str, tuple[float, float]] | None:
    """The same metrics applied to the final poses the paper reports."""
    p = cfg.paper
    if p is None or p.final_leader is None:
        return None
    poses: dict[str, Pose] = {"leader": tuple(p.final_leader)}  # type: ignore[dict-item]
    for rid, pose in zip(cfg.follower_ids, p.final_followers, strict=False):
        poses[rid] = tuple(pose)  # type: ignore[assignment]
    return robot_errors(cfg, poses)


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def build_result(cfg: Config, *, config_path: str, seed: int, completed: bool, ticks: int,
                 sim_time_s: float, wall_time_s: float, poses: dict[str, Pose],
                 collisions: list[dict], min_separation: float, min_clearance: float,
                 mode: str, events: list[dict] | None = None,
                 extra: dict[str, Any] | None = None, reason: str = "",
                 slots: dict[str, tuple[float, float]] | None = None,
                 parked: list[str] | None = None) -> dict[str, Any]:
    errors = robot_errors(cfg, poses, slots)
    robots = []
    for rid, pose in poses.items():
        role = "leader" if rid == "leader" else "follower"
        dist, ang = errors.get(rid, (math.nan, math.nan))
        robots.append({"id": rid, "role": role, "final_pose": [float(v) for v in pose],
                       "distance_error_m": _finite(dist), "angle_error_rad": _finite(ang)})
    result: dict[str, Any] = {
        "config": config_path, "name": cfg.name, "mode": mode, "seed": seed, "dt": cfg.sim.dt,
        "completed": completed, "reason": reason, "parked": parked or [],
        "sim_time_s": sim_time_s, "wall_time_s": wall_time_s,
        "ticks": ticks, "collisions": collisions,
        "min_separation_m": _finite(min_separation),
        "min_obstacle_clearance_m": _finite(min_clearance),
        "robots": robots, "events": events or [],
    }
    if cfg.paper is not None:
        result["paper"] = {"duration_s": cfg.paper.duration_s,
                           "final_leader": cfg.paper.final_leader,
                           "final_followers": cfg.paper.final_followers}
    if extra:
        result.update(extra)
    return result


def run_succeeded(result: dict[str, Any]) -> bool:
    """Converged (every robot on target), no collision, no robot parked."""
    return bool(result["completed"]) and not result["collisions"] and not result["parked"]


def write_text_atomic(path: Path, text: str) -> None:
    """Write via a temporary file and rename, so no half-written file is seen."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json_atomic(path: Path, data: Any) -> None:
    write_text_atomic(path, json.dumps(data, indent=2) + "\n")
