"""What a run leaves behind: its id, its folder and its ``result.json``.

:func:`build_result` makes the typed result (:mod:`swarm.runner.result`) of world's
``done`` payload; :func:`swarm.runner.finish.finish_run` writes and reports it.
"""

from __future__ import annotations

import math
import os
import secrets
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from swarm.config import Config
from swarm.model.formation import robot_errors
from swarm.model.kinematics import Pose
from swarm.model.scenario import Scenario
from swarm.runner.result import (
    RESULT_VERSION,
    Collision,
    Event,
    Paper,
    Parent,
    Result,
    Robot,
    SettlingBand,
)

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


def _xyt(pose: list[float] | None) -> tuple[float, float, float] | None:
    return None if pose is None else (pose[0], pose[1], pose[2])


@dataclass(frozen=True)
class ForkSpec:
    """A fork (``swarm up --from FILE --at T``): the parent's log ``file``, its run id,
    the snapshot it starts from (its ``tick``; ``snapshot``: a
    :class:`swarm.logs.snapshots.RunSnapshot`) and the changes made, as given
    (``--law lphi``, ``--set apf.k_att=0.9``, ...), in the order applied."""

    file: str
    parent_run: str
    tick: int
    changes: tuple[str, ...] = ()
    snapshot: Any = field(default=None, compare=False, repr=False)

    def metadata(self) -> dict[str, str]:
        """The fork's log's ``fork`` metadata record."""
        return {"parent_run": self.parent_run, "parent_file": self.file,
                "tick": str(self.tick), "changes": "\n".join(self.changes)}


@dataclass(frozen=True)
class RunContext:
    """What every run knows of itself before it starts (``fork``: what it was forked
    from, if it is a fork)."""

    cfg: Config
    scenario: Scenario
    config_path: str
    out_dir: Path
    seed: int
    run_id: str
    mode: Literal["distributed", "in-process"]
    fork: ForkSpec | None = None


def build_result(ctx: RunContext, done: dict[str, Any], wall_time_s: float,
                 events: list[dict[str, Any]], extra: dict[str, Any]) -> Result:
    """``result.json`` of a run from world's ``done`` payload, the launcher's ``events``
    and what only this kind of run has (``extra``: fields of :class:`Result`)."""
    poses: dict[str, Pose] = {r: (p[0], p[1], p[2]) for r, p in done["poses"].items()}
    slots = {r: (v[0], v[1]) for r, v in done.get("slots", {}).items()}
    errors = errors_of(ctx.scenario, poses, slots)
    metrics = done.get("metrics") or {}
    transient = metrics.get("robots", {})
    robots = []
    references = ctx.scenario.reference_map()
    for rid, pose in poses.items():
        dist, ang = errors.get(rid, (math.nan, math.nan))
        role: Literal["leader", "follower"] = "leader" if rid == "leader" else "follower"
        reference: dict[str, Any] = {} if role == "leader" else {
            "reference": references.get(rid, "leader")}
        robots.append(Robot(id=rid, role=role, **reference,
                            final_pose=(float(pose[0]), float(pose[1]), float(pose[2])),
                            distance_error_m=_finite(dist), angle_error_rad=_finite(ang),
                            **transient.get(rid, {})))
    cfg = ctx.cfg
    paper: dict[str, Any] = {} if cfg.paper is None else {"paper": Paper(
        duration_s=cfg.paper.duration_s, final_leader=_xyt(cfg.paper.final_leader),
        final_followers=[(p[0], p[1], p[2]) for p in cfg.paper.final_followers])}
    return Result(
        result_version=RESULT_VERSION,
        config=ctx.config_path, name=cfg.name, preset=cfg.preset, mode=ctx.mode,
        seed=ctx.seed, dt=cfg.sim.dt, completed=bool(done["completed"]),
        reason=str(done.get("reason", "")), parked=list(done.get("parked", [])),
        # joined by hand, never announced: not of the configured swarm (docs/resilience.md)
        parked_joiners=list(done.get("parked_joiners", [])),
        sim_time_s=float(done["sim_time_s"]), wall_time_s=wall_time_s,
        ticks=int(done["ticks"]),
        collisions=[Collision.model_validate(c) for c in done["collisions"]],
        min_separation_m=_finite(float(done["min_separation_m"])),
        min_obstacle_clearance_m=_finite(float(done["min_obstacle_clearance_m"])),
        robots=robots, events=[Event.model_validate(e) for e in events], run_id=ctx.run_id,
        time_to_formation_s=metrics.get("time_to_formation_s"),
        settling_band=SettlingBand(m=metrics.get("band_m"), rad=metrics.get("band_rad")),
        **paper, **_own_metrics(done), **_fork(ctx.fork), **_counts(done), **extra)


def _fork(fork: ForkSpec | None) -> dict[str, Any]:
    """``parent`` and ``changes`` of a fork's result."""
    if fork is None:
        return {}
    return {"parent": Parent(run_id=fork.parent_run, file=fork.file, tick=fork.tick),
            "changes": list(fork.changes)}


def _counts(done: dict[str, Any]) -> dict[str, Any]:
    """``counts``: what world put on each key of the log (done's; absent from a world of
    a release before them)."""
    counts = done.get("counts")
    return {} if counts is None else {"counts": {str(k): int(v) for k, v in counts.items()}}


def _own_metrics(done: dict[str, Any]) -> dict[str, Any]:
    """``metrics`` and ``metric_errors`` of a run whose config has metric plug-ins."""
    if "custom_metrics" not in done:
        return {}
    return {"metrics": dict(done["custom_metrics"]),
            "metric_errors": dict(done.get("metric_errors") or {})}


#: The recorder's liveliness token (``alive/recorder/recorder``), as world's ``leave``
#: event names it.
RECORDER_TOKEN = "recorder/recorder"


def recorder_exit(events: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The event that says why a recorder's log is not whole, if any, in this order:
    its ``process_exit`` (it died before the run ended; world's ``leave`` of its token
    comes too, often first), world's ``leave`` of its token alone (its session was lost
    during the run: a recorder frozen longer than the lease is dropped by the router,
    and the ticks until it is back are missing from the log, though it may log the
    run's end), or ``recorder_stopped`` (it was still logging when the launcher's wait
    for it ran out, and was stopped)."""
    causes = [(rank, e) for e in events if (rank := _recorder_loss_rank(e)) is not None]
    return min(causes, key=lambda c: c[0])[1] if causes else None  # min: the first of a rank


def _recorder_loss_rank(event: dict[str, Any]) -> int | None:
    """Where ``event`` stands among :func:`recorder_exit`'s causes (None: no cause)."""
    if event["kind"] == "process_exit" and event.get("process") == "recorder":
        return 0
    if event["kind"] == "leave" and event.get("token") == RECORDER_TOKEN:
        return 1
    return 2 if event["kind"] == "recorder_stopped" else None
