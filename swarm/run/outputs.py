"""What a run leaves behind: its id, its folder, ``result.json`` and the summary.

Both the distributed launch and the in-process run end in :func:`finish_run`,
which builds ``result.json`` from world's ``done`` payload, writes it
atomically, prints the result table and gives the exit code.
"""

from __future__ import annotations

import math
import os
import secrets
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console

from swarm.config import Config
from swarm.files import write_json_atomic
from swarm.model.formation import robot_errors
from swarm.model.kinematics import Pose
from swarm.model.scenario import Scenario

#: What the model issue holds every robot to (the paper claims 0.1 / 0.1).
ACCURACY_M = 0.02
ACCURACY_RAD = 0.02


def new_run_id(name: str) -> str:
    """A run id, unique on this host: ``<config name>-<pid>-<6 hex digits>``."""
    return f"{name}-{os.getpid()}-{secrets.token_hex(3)}"


def default_run_dir(name: str) -> Path:
    """``runs/<name>-<timestamp>`` (with ``-2``, ``-3``, ... if it exists)."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{name}-{stamp}"
    candidate, n = base, 1
    while candidate.exists():
        n += 1
        candidate = base.with_name(f"{base.name}-{n}")
    return candidate


def resolve_run_dir(out: str | None, name: str) -> Path:
    """``--out DIR`` if given, else the default run folder of ``name``."""
    return Path(out) if out else default_run_dir(name)


def errors_of(sc: Scenario, poses: dict[str, Pose],
              slots: dict[str, tuple[float, float]] | None = None
              ) -> dict[str, tuple[float, float]]:
    """The paper's error metrics of every robot in ``poses``; a follower's slot from
    ``slots`` (world's, which knows joiners) or the scenario, measured against its
    reference (the scenario's; a joiner's by hand is the leader)."""
    return robot_errors(sc.leader_goal, poses, {**sc.slot_map(), **(slots or {})},
                        sc.reference_map())


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


@dataclass(frozen=True)
class RunContext:
    """What every run knows of itself before it starts."""

    cfg: Config
    scenario: Scenario
    config_path: str
    out_dir: Path
    seed: int
    run_id: str
    mode: str  # "distributed" or "in-process"


def build_result(ctx: RunContext, done: dict[str, Any], wall_time_s: float,
                 events: list[dict[str, Any]], extra: dict[str, Any]) -> dict[str, Any]:
    """``result.json`` of a run from world's ``done`` payload."""
    poses: dict[str, Pose] = {r: (p[0], p[1], p[2]) for r, p in done["poses"].items()}
    slots = {r: (v[0], v[1]) for r, v in done.get("slots", {}).items()}
    errors = errors_of(ctx.scenario, poses, slots)
    metrics = done.get("metrics") or {}
    transient = metrics.get("robots", {})
    robots = []
    references = ctx.scenario.reference_map()
    for rid, pose in poses.items():
        dist, ang = errors.get(rid, (math.nan, math.nan))
        role = "leader" if rid == "leader" else "follower"
        robots.append({"id": rid, "role": role,
                       **({} if role == "leader" else
                          {"reference": references.get(rid, "leader")}),
                       "final_pose": [float(v) for v in pose],
                       "distance_error_m": _finite(dist), "angle_error_rad": _finite(ang),
                       **transient.get(rid, {})})
    cfg = ctx.cfg
    result: dict[str, Any] = {
        "config": ctx.config_path, "name": cfg.name, "preset": cfg.preset, "mode": ctx.mode,
        "seed": ctx.seed,
        "dt": cfg.sim.dt, "completed": bool(done["completed"]),
        "reason": str(done.get("reason", "")), "parked": list(done.get("parked", [])),
        "sim_time_s": float(done["sim_time_s"]), "wall_time_s": wall_time_s,
        "ticks": int(done["ticks"]), "collisions": done["collisions"],
        "min_separation_m": _finite(float(done["min_separation_m"])),
        "min_obstacle_clearance_m": _finite(float(done["min_obstacle_clearance_m"])),
        "robots": robots, "events": events, "run_id": ctx.run_id,
        "time_to_formation_s": metrics.get("time_to_formation_s"),
        "settling_band": {"m": metrics.get("band_m"), "rad": metrics.get("band_rad")},
    }
    if cfg.paper is not None:
        result["paper"] = {"duration_s": cfg.paper.duration_s,
                           "final_leader": cfg.paper.final_leader,
                           "final_followers": cfg.paper.final_followers}
    result.update(extra)
    return result


def run_succeeded(result: dict[str, Any]) -> bool:
    """Converged (every robot on target), no collision, no robot parked."""
    return bool(result["completed"]) and not result["collisions"] and not result["parked"]


def recorder_exit(events: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The ``process_exit`` event of a recorder that died before the run ended, if any:
    the run's log stops where it did."""
    return next((e for e in events if e["kind"] == "process_exit"
                 and e["process"] == "recorder"), None)


def finish_run(ctx: RunContext, done: dict[str, Any], wall_time_s: float,
               events: list[dict[str, Any]], extra: dict[str, Any], console: Console) -> int:
    """Write ``result.json``, print the result beside the paper's; the exit code."""
    from swarm.run.report import print_summary

    result = build_result(ctx, done, wall_time_s, events, extra)
    write_json_atomic(ctx.out_dir / "result.json", result)
    print_summary(console, ctx.cfg, ctx.scenario, result)
    mcap = result.get("mcap")
    lost = recorder_exit(events)
    if mcap and result.get("mcap_complete") is False and lost is not None:
        console.print(f"wrote {ctx.out_dir / 'result.json'}; [yellow]{ctx.out_dir / mcap} is "
                      f"incomplete[/]: the recorder exited ({lost['exit_code']}) at t = "
                      f"{lost['t']:.2f} s (swarm log recover rewrites what it holds)")
    else:
        console.print(f"wrote {ctx.out_dir / 'result.json'}"
                      + (f" and {ctx.out_dir / mcap}" if mcap else ""))
    return 0 if run_succeeded(result) else 1
