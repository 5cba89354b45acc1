"""Run configuration: the TOML schema, its defaults and its validation.

Every number the paper leaves open lives here with a default; the reasons for
each default are in ``configs/README.md``. :func:`load_config` turns any
problem into a :class:`ConfigError` whose message is one line naming the file,
the key and the reason.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from swarm.model.apf import ApfParams
from swarm.model.faults import Burst, FaultPlan, LinkOverride, LinkSpec
from swarm.model.gotopose import GoToPoseGains, eq15_violations
from swarm.model.kinematics import Pose as Pose3
from swarm.model.noise import DiffDrive, NoiseSpec
from swarm.model.scenario import (
    MAX_ROBOTS,
    RESERVED_IDS,
    FollowerSpec,
    LawSpec,
    MapSpec,
    Scenario,
    ScheduledJoin,
    Slot,
)
from swarm.model.scenario import ROBOT_ID_PATTERN as ID_PATTERN

Num = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Pos = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0)]
NonNeg = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0)]
Point = Annotated[list[Num], Field(min_length=2, max_length=2)]
Pose = Annotated[list[Num], Field(min_length=3, max_length=3)]


class ConfigError(ValueError):
    """A config problem, already formatted as ``file: key: reason``."""


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SimSection(_Section):
    dt: Pos = 0.05
    max_time_s: Pos = 600.0
    tick_deadline_s: Pos = 5.0
    seed: Annotated[int, Field(strict=True, ge=0)] = 0


class WorldSection(_Section):
    obstacles: list[Point] = []
    bounds: Annotated[list[Num], Field(min_length=4, max_length=4)] | None = None
    robot_radius: Pos = 0.15
    bounds_margin: NonNeg = 3.0

    @model_validator(mode="after")
    def _bounds_ordered(self) -> WorldSection:
        if self.bounds is not None and not (
            self.bounds[0] < self.bounds[2] and self.bounds[1] < self.bounds[3]
        ):
            raise ValueError(
                "bounds must be [xmin, ymin, xmax, ymax] with xmin < xmax, ymin < ymax")
        return self


class PlannerSection(_Section):
    connectivity: Literal[4, 8] = 8
    inflation_m: NonNeg | None = None  # default: the robot radius


class LeaderSection(_Section):
    start: Pose
    goal: Pose
    k_rho: Num = 0.5
    k_alpha: Num = 1.5
    k_beta: Num = -0.4
    v_max: Pos = 0.3
    omega_max: Pos = 1.0
    waypoint_radius_m: Pos = 0.3
    goal_tolerance_m: Pos = 0.01
    goal_tolerance_rad: Pos = 0.01
    allow_reverse: bool = True
    final_approach_m: Pos = 1.0

    @model_validator(mode="after")
    def _eq15(self) -> LeaderSection:
        problems = eq15_violations(self.k_rho, self.k_alpha, self.k_beta)
        if problems:
            raise ValueError("gains violate eq. 15: " + "; ".join(problems))
        return self


class ApfSection(_Section):
    k_att: Pos = 0.5
    k_rep: NonNeg = 0.05
    eps0_obstacle_m: Pos = 0.6
    eps0_robot_m: Pos = 0.8
    v_max: Pos = 0.6
    omega_max: Pos = 2.0
    heading_gain: Pos = 2.0
    stop_tolerance_m: Pos = 0.01
    speed_alignment: Literal["cosine", "none"] = "cosine"
    align_heading: bool = True
    align_tolerance_rad: Pos = 0.02
    swirl: NonNeg = 1.0
    guidance: Literal["line_of_sight", "none"] = "line_of_sight"


#: A law's name: a built-in, an entry point of ``swarm.laws`` or ``module:attr``.
LawName = Annotated[str, Field(strict=True, min_length=1, max_length=200,
                               pattern=r"^[A-Za-z0-9_.:\-]+$")]


class FollowerSection(_Section):
    id: Annotated[str, Field(pattern=ID_PATTERN)] | None = None
    start: Pose
    d: Pos
    phi: Num
    #: the robot it keeps formation on: the leader (default) or a follower's id
    reference: Annotated[str, Field(pattern=ID_PATTERN)] | None = None
    law: LawName | None = None  # default: [laws] default
    law_params: dict[str, Any] | None = None  # over [laws.params] of its law


class LawsSection(_Section):
    """The followers' laws (docs/laws.md): ``default``, the law of every follower that
    names none; ``params``, law name -> its parameters for every follower that runs it
    (a follower's own ``law_params`` on top); ``sensing_radius_m``, how far a law sees
    other robots (default: 3 m, or the apf's ε0 if larger)."""

    default: LawName = "apf"
    params: dict[str, dict[str, Any]] = {}
    sensing_radius_m: Pos | None = None


Prob = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=1)]
#: The longest latency or jitter a link may have (simulated s, about 11.6 days): any
#: finite value had been taken, and one near 1e308 made a delay of +inf.
MAX_DELAY_S = 1e6
Delay = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=MAX_DELAY_S)]


class BurstSection(_Section):
    """Gilbert–Elliott loss: good → bad with p, bad → good with r (mean burst 1/r)."""

    p: Prob
    r: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=1)]
    loss_good: Prob = 0.0
    loss_bad: Prob = 1.0


class LinkFaultsSection(_Section):
    """Overrides for one link or group; a key left out keeps the [faults] value."""

    latency_s: Delay | None = None
    jitter_s: Delay | None = None
    jitter: Literal["uniform", "normal"] | None = None
    dropout: Prob | None = None
    burst: BurstSection | None = None
    reorder: bool | None = None
    after_s: NonNeg | None = None
    until_s: Pos | None = None


class HangSection(_Section):
    """A controller whose loop hangs: at simulated time ``at_s`` its process blocks for
    ``wall_s`` seconds of wall-clock time, its zenoh session still up (distributed
    runs only: what the lockstep watchdog, ``sim.tick_deadline_s``, is for)."""

    robot: Annotated[str, Field(pattern=ID_PATTERN)]
    at_s: NonNeg
    wall_s: Pos


class FaultsSection(_Section):
    """Simulated network faults; the values here apply to every link."""

    latency_s: Delay = 0.0
    jitter_s: Delay = 0.0
    jitter: Literal["uniform", "normal"] = "uniform"
    dropout: Prob = 0.0
    burst: BurstSection | None = None
    reorder: bool = False
    staleness_s: Pos = 1.0
    links: dict[str, LinkFaultsSection] = {}
    hangs: list[HangSection] = []


class JoinSection(FollowerSection):
    id: Annotated[str, Field(pattern=ID_PATTERN)]


class EventSection(_Section):
    """Something scheduled in simulated time; for now a follower joining."""

    at: NonNeg
    join: JoinSection


class NoiseSection(_Section):
    """Robot-level uncertainty (swarm/model/noise.py); zero: none."""

    pose_sigma_m: NonNeg = 0.0
    heading_sigma_rad: NonNeg = 0.0
    v_sigma_mps: NonNeg = 0.0
    omega_sigma_radps: NonNeg = 0.0


class RobotSection(_Section):
    """A differential drive: both keys, or neither (an ideal unicycle)."""

    wheel_base_m: Pos | None = None
    max_wheel_speed_mps: Pos | None = None

    @model_validator(mode="after")
    def _both_or_neither(self) -> RobotSection:
        if (self.wheel_base_m is None) != (self.max_wheel_speed_mps is None):
            raise ValueError("give wheel_base_m and max_wheel_speed_mps together, or neither")
        return self


class MetricsSection(_Section):
    """The band within which a robot counts as settled (swarm/model/metrics.py), and
    the run's own metrics: ``plugins``, names of metric plug-ins (docs/metrics.md)."""

    band_m: Pos = 0.05
    band_rad: Pos = 0.05
    plugins: Annotated[list[Annotated[str, Field(min_length=1, max_length=200)]],
                       Field(max_length=16)] = []


#: The default of ``[log] per_robot_max`` (``swarm.logs.mirror`` says why 64).
PER_ROBOT_LOG_MAX = 64
#: The default of ``[log] snapshot_every_s`` (docs/replay.md gives its cost).
SNAPSHOT_EVERY_S = 5.0


class LogSection(_Section):
    """What the run log holds per robot (swarm/logs/mirror.py, docs/protocol.md).

    Every run is logged per tick (the clock, ``notes`` and ``cmds``: one record a
    tick each, swarm/logs/layout.py). A run of at most ``per_robot_max`` robots
    (the leader, the followers and the scheduled joins) also gets Foxglove
    channels per robot (``/foxglove/pose/<robot>``, the live view's
    ``/swarm/errors/<robot>``) and its scene every 10 ticks; a larger one is seen
    in the scene only, every 20 ticks.
    """

    per_robot_max: Annotated[int, Field(strict=True, ge=0)] = PER_ROBOT_LOG_MAX
    #: World and every controller put a snapshot of their state every this many
    #: simulated seconds (rounded to whole ticks, one at least), at the ticks that are
    #: multiples of it, tick 0 too: a fork starts from one (``swarm up --from``,
    #: docs/replay.md). 0: none.
    snapshot_every_s: NonNeg = SNAPSHOT_EVERY_S


class PaperSection(_Section):
    final_leader: Pose | None = None
    final_followers: list[Pose] = []
    duration_s: Pos | None = None
    figure: str | None = None


#: A run name: it names the run folder and becomes part of every bus key, so only
#: characters that are safe in both (no path separator, no "..", no zenoh wildcard).
RUN_NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$"
RUN_NAME_RULE = "letters, digits, '_' and '-', at most 64, starting with a letter or digit"


def is_run_name(text: str) -> bool:
    """Whether ``text`` is a safe run name (see RUN_NAME_PATTERN)."""
    return re.fullmatch(RUN_NAME_PATTERN, text) is not None


#: What ``preset = "paper"`` switches off: every refinement of ours, so that the
#: followers run Algorithm 1 and the leader the law of eq. (12) as printed.
PAPER_APF: dict[str, Any] = {"guidance": "none", "swirl": 0.0, "speed_alignment": "none",
                             "heading_gain": 1.0, "align_heading": False}
PAPER_LEADER: dict[str, Any] = {"printed": True, "allow_reverse": False}


class Config(_Section):
    name: str = "run"
    preset: Literal["swarm", "paper"] = "swarm"
    description: str = ""
    sim: SimSection = SimSection()
    world: WorldSection = WorldSection()
    planner: PlannerSection = PlannerSection()
    leader: LeaderSection
    apf: ApfSection = ApfSection()
    laws: LawsSection = LawsSection()
    followers: list[FollowerSection] = []
    faults: FaultsSection = FaultsSection()
    events: list[EventSection] = []
    metrics: MetricsSection = MetricsSection()
    log: LogSection = LogSection()
    noise: NoiseSection = NoiseSection()
    robot: RobotSection = RobotSection()
    paper: PaperSection | None = None

    @field_validator("name")
    @classmethod
    def _safe_name(cls, value: str) -> str:
        if not is_run_name(value):
            raise ValueError(f"{value!r} is not a run name ({RUN_NAME_RULE}): it names the "
                             "run folder and the bus keys")
        return value

    # ---- derived views used by the model layer ----------------------------
    @property
    def follower_ids(self) -> list[str]:
        return [f.id or f"f{i + 1}" for i, f in enumerate(self.followers)]

    @property
    def robot_ids(self) -> list[str]:
        return ["leader", *self.follower_ids]

    @property
    def scheduled_join_ids(self) -> list[str]:
        return [e.join.id for e in self.events]

    @property
    def bounds(self) -> list[float]:
        """[xmin, ymin, xmax, ymax] (m): world.bounds, or every point given plus a margin."""
        if self.world.bounds is not None:
            return list(self.world.bounds)
        pts = [self.leader.start[:2], self.leader.goal[:2]]
        pts += [f.start[:2] for f in self.followers] + [list(o) for o in self.world.obstacles]
        pts += [e.join.start[:2] for e in self.events]
        m = self.world.bounds_margin
        return [min(p[0] for p in pts) - m, min(p[1] for p in pts) - m,
                max(p[0] for p in pts) + m, max(p[1] for p in pts) + m]

    @property
    def inflation(self) -> float:
        """The planner's inflation (m): planner.inflation_m, else the robot radius."""
        p = self.planner.inflation_m
        return self.world.robot_radius if p is None else p


def _pose(values: list[float]) -> Pose3:
    return (values[0], values[1], values[2])


def _burst(b: BurstSection | None) -> Burst | None:
    return None if b is None else Burst(b.p, b.r, b.loss_good, b.loss_bad)


def fault_plan(f: FaultsSection) -> FaultPlan:
    """The model's fault plan of a ``[faults]`` section (run-wide, groups, links)."""
    base = LinkSpec(f.latency_s, f.jitter_s, f.jitter, f.dropout, _burst(f.burst), f.reorder)
    overrides = {
        name: LinkOverride(o.latency_s, o.jitter_s, o.jitter, o.dropout, _burst(o.burst),
                           o.reorder, o.after_s, o.until_s)
        for name, o in f.links.items()}
    return FaultPlan(base, overrides, f.staleness_s)


#: The sensing radius of a config that gives none (m); at least the apf's ε0 of robots,
#: so that the apf law sees every robot that repels it.
SENSING_RADIUS_M = 3.0


def law_spec(cfg: Config, law: str | None, own: dict[str, Any]) -> LawSpec:
    """A follower's law: its own name or ``[laws] default``, with ``[laws.params]`` of
    that law and its own ``law_params`` on top."""
    name = law or cfg.laws.default
    return LawSpec(name, {**cfg.laws.params.get(name, {}), **own})


def _follower_spec(cfg: Config, rid: str, f: FollowerSection) -> FollowerSpec:
    return FollowerSpec(rid, _pose(f.start), Slot(f.d, f.phi, f.reference or "leader"),
                        law_spec(cfg, f.law, f.law_params or {}))


def to_scenario(cfg: Config) -> Scenario:
    """The model's view of a validated config: every value it needs, nothing else."""
    ld, a, w = cfg.leader, cfg.apf, cfg.world
    gains = GoToPoseGains(ld.k_rho, ld.k_alpha, ld.k_beta, ld.v_max, ld.omega_max,
                          ld.waypoint_radius_m, ld.goal_tolerance_m, ld.goal_tolerance_rad,
                          ld.allow_reverse, ld.final_approach_m)
    apf = ApfParams(a.k_att, a.k_rep, a.eps0_obstacle_m, a.eps0_robot_m, a.v_max,
                    a.omega_max, a.heading_gain, a.stop_tolerance_m, a.speed_alignment,
                    a.align_heading, a.align_tolerance_rad, a.swirl, a.guidance)
    if cfg.preset == "paper":
        apf = dataclasses.replace(apf, **PAPER_APF)
        gains = dataclasses.replace(gains, **PAPER_LEADER)
    b = cfg.bounds
    world_map = MapSpec(tuple((o[0], o[1]) for o in w.obstacles), (b[0], b[1], b[2], b[3]),
                        w.robot_radius, cfg.inflation, cfg.planner.connectivity)
    followers = tuple(_follower_spec(cfg, rid, f)
                      for rid, f in zip(cfg.follower_ids, cfg.followers, strict=True))
    joins = tuple(ScheduledJoin(round(e.at / cfg.sim.dt), _follower_spec(cfg, e.join.id, e.join))
                  for e in cfg.events)
    n, r = cfg.noise, cfg.robot
    drive = None if r.wheel_base_m is None or r.max_wheel_speed_mps is None else \
        DiffDrive(r.wheel_base_m, r.max_wheel_speed_mps)
    return Scenario(cfg.sim.dt, cfg.sim.max_time_s, world_map, _pose(ld.start), _pose(ld.goal),
                    gains, apf, followers, joins, fault_plan(cfg.faults),
                    cfg.metrics.band_m, cfg.metrics.band_rad,
                    NoiseSpec(n.pose_sigma_m, n.heading_sigma_rad, n.v_sigma_mps,
                              n.omega_sigma_radps), drive, law_spec(cfg, None, {}),
                    sensing_radius(cfg), cfg.sim.tick_deadline_s, tuple(cfg.metrics.plugins),
                    snapshot_ticks(cfg))


def snapshot_ticks(cfg: Config) -> int:
    """``[log] snapshot_every_s`` in ticks: rounded, one at least (0: no snapshots)."""
    every = cfg.log.snapshot_every_s
    return 0 if every == 0 else max(1, round(every / cfg.sim.dt))


def sensing_radius(cfg: Config) -> float:
    """``[laws] sensing_radius_m``, else :data:`SENSING_RADIUS_M` or the apf's ε0 of
    robots if that is larger."""
    given = cfg.laws.sensing_radius_m
    return given if given is not None else max(SENSING_RADIUS_M, cfg.apf.eps0_robot_m)


def _format_loc(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


#: Most ticks a run may have (``sim.max_time_s / sim.dt``): 10 million is 139 hours at
#: 20 Hz, or 600 s at a 60 µs step; a step of 1 ns was taken, and logged 436 MB in 2 min.
MAX_TICKS = 10_000_000


#: A check that needs more than one key: (key, reason) of the first problem, or None.
Problem = tuple[str, str] | None


def _check_length(cfg: Config) -> Problem:
    """A run of at most MAX_TICKS ticks, every scheduled event within it."""
    ticks = cfg.sim.max_time_s / cfg.sim.dt
    if ticks > MAX_TICKS:
        return "sim.dt", (f"{cfg.sim.max_time_s:g} s in steps of {cfg.sim.dt:g} s is "
                          f"{ticks:.3g} ticks; at most {MAX_TICKS:,} (a longer step, or a "
                          "shorter sim.max_time_s)")
    for i, e in enumerate(cfg.events):
        if e.at > cfg.sim.max_time_s:
            return f"events[{i}].at", (f"{e.at:g} s is after the run's end "
                                       f"(sim.max_time_s = {cfg.sim.max_time_s:g} s)")
    return None


def _check_ids(cfg: Config) -> Problem:
    """At most MAX_ROBOTS robots, their ids unique and none reserved."""
    ids = cfg.follower_ids + cfg.scheduled_join_ids
    if len(ids) + 1 > MAX_ROBOTS:
        return "followers", (f"{len(ids):,} followers and joins; one run may have "
                             f"{MAX_ROBOTS:,} robots, the leader included")
    if len(set(ids)) != len(ids) or any(i in RESERVED_IDS for i in ids):
        return "followers", (f"follower ids must be unique and none of "
                             f"{', '.join(RESERVED_IDS)} (got {ids})")
    return None


def _check_fault_targets(cfg: Config) -> Problem:
    """Every hang names a robot of the run; every per-link fault a link of it."""
    ids = cfg.follower_ids + cfg.scheduled_join_ids
    for i, h in enumerate(cfg.faults.hangs):
        if h.robot != "leader" and h.robot not in ids:
            return f"faults.hangs[{i}].robot", (f"{h.robot!r} is no robot of this run "
                                                f"(leader, {', '.join(ids) or 'no follower'})")
    ends = {"leader", "followers", *ids}
    for link in cfg.faults.links:
        src, arrow, dst = link.partition("->")
        if not arrow or not ((src == "world" and dst in ends) or (dst == "world" and src in ends)):
            return f"faults.links.{link}", (
                "not a link: use world->leader, leader->world, world->followers, "
                "followers->world, world->ID or ID->world for a follower ID")
    return None


def _starts(cfg: Config) -> list[tuple[str, list[float]]]:
    """(key, start pose) of the leader and every follower of the config."""
    return [("leader.start", cfg.leader.start)] + [
        (f"followers[{i}].start", f.start) for i, f in enumerate(cfg.followers)]


def _check_places(cfg: Config) -> Problem:
    """Every start and the goal on the map and clear of the obstacles; every slot one
    the formation can settle in; no two starts overlapping."""
    from swarm.model.formation import slot_refusal
    from swarm.model.neighbours import pairs_within
    from swarm.model.obstacles import ObstacleIndex

    index = ObstacleIndex(cfg.world.obstacles)
    r = cfg.world.robot_radius
    starts = _starts(cfg)
    joins = [(f"events[{i}].join.start", e.join.start) for i, e in enumerate(cfg.events)]
    xmin, ymin, xmax, ymax = cfg.bounds
    for key, p in [*starts, *joins, ("leader.goal", cfg.leader.goal)]:
        if not (xmin <= p[0] <= xmax and ymin <= p[1] <= ymax):
            return key, f"{p[:2]} is outside world.bounds {cfg.bounds}"
        if index.distance(p[0], p[1]) < r:
            return key, f"{p[:2]} is inside an obstacle (closer than robot_radius {r} m to a cell)"
    goal = (cfg.leader.goal[0], cfg.leader.goal[1], cfg.leader.goal[2])
    slots = [(f"followers[{i}]", f.d, f.phi) for i, f in enumerate(cfg.followers)] + [
        (f"events[{i}].join", e.join.d, e.join.phi) for i, e in enumerate(cfg.events)]
    for key, d, phi in slots:  # where the formation must settle: a slot it can reach
        refusal = slot_refusal(goal, d, phi, (xmin, ymin, xmax, ymax), index, r)
        if refusal is not None:
            return key, refusal
    overlaps, _ = pairs_within({str(i): p for i, (_, p) in enumerate(starts)}, 2 * r, 2 * r)
    if overlaps:
        a, b = min((int(a), int(b)) for a, b in overlaps)
        return starts[b][0], f"robot overlaps {starts[a][0]} at the start"
    return None


def _check_plan(cfg: Config) -> Problem:
    """A* finds the leader a path from its start to its goal."""
    from swarm.model.grid import OccupancyGrid, PlanningError, plan_path

    grid = OccupancyGrid.from_bounds(cfg.bounds, cfg.world.obstacles, cfg.inflation)
    start, goal = cfg.leader.start, cfg.leader.goal
    try:
        plan_path(grid, (start[0], start[1]), (goal[0], goal[1]), cfg.planner.connectivity)
    except PlanningError as exc:
        return "leader.goal", str(exc)
    return None


def _check_paper(cfg: Config) -> Problem:
    """The paper's final follower poses, if given, one per follower."""
    if cfg.paper is not None and cfg.paper.final_followers and \
            len(cfg.paper.final_followers) != len(cfg.followers):
        return "paper.final_followers", (
            f"has {len(cfg.paper.final_followers)} poses for {len(cfg.followers)} followers")
    return None


def _check_references(cfg: Config) -> Problem:
    """Each follower's reference is the leader or a follower of ``[[followers]]`` (a
    scheduled join's too: those are there from tick 0), not itself, and no chain of
    references closes on itself."""
    from swarm.model.formation import reference_cycle

    ids = cfg.follower_ids
    entries = [(f"followers[{i}]", rid, f) for i, (rid, f) in
               enumerate(zip(ids, cfg.followers, strict=True))] + \
        [(f"events[{i}].join", e.join.id, e.join) for i, e in enumerate(cfg.events)]
    refs: dict[str, str] = {}
    for key, rid, f in entries:
        ref = f.reference
        if ref is None or ref == "leader":
            continue
        if ref == rid:
            return f"{key}.reference", f"{rid!r} cannot keep formation on itself"
        if ref not in ids:
            return f"{key}.reference", (f"{ref!r} is no robot of [[followers]] (leader, "
                                        f"{', '.join(ids) or 'no follower'})")
        refs[rid] = ref
    cycle = reference_cycle(refs)
    if cycle is not None:
        key = next(k for k, rid, _ in entries if rid == cycle[0])
        return f"{key}.reference", ("the references go round in a cycle: "
                                    + " -> ".join([*cycle, cycle[0]]))
    return None


def _check_metrics(cfg: Config) -> Problem:
    """Every metric plug-in can be had (built-in, entry point or module:attr)."""
    from swarm.model.metric_plugins import MetricError, resolve_metric

    for i, name in enumerate(cfg.metrics.plugins):
        try:
            resolve_metric(name)
        except MetricError as exc:
            return f"metrics.plugins[{i}]", str(exc)
    if len(set(cfg.metrics.plugins)) != len(cfg.metrics.plugins):
        return "metrics.plugins", "a metric is named twice"
    return None


def _check_laws(cfg: Config) -> Problem:
    """Every follower's law is built once, for its slot: an unknown name, an import
    that fails or params the law refuses are this config's problem, before any run."""
    from swarm.model.laws.contract import LawError
    from swarm.model.runtime import follower_driver

    sc = to_scenario(cfg)
    keys = [f"followers[{i}]" for i in range(len(cfg.followers))] + \
        [f"events[{i}].join" for i in range(len(cfg.events))]
    own = [*cfg.followers, *(e.join for e in cfg.events)]
    for key, spec, f in zip(keys, (*sc.followers, *(j.follower for j in sc.joins)), own,
                            strict=True):
        try:
            follower_driver(sc, spec.id)
        except LawError as exc:
            # the key that chose the law or its params: its own, else the run's default
            where = ".law" if f.law is not None else ".law_params" if f.law_params else None
            return (key + where if where else "laws.default"), str(exc)
    if not cfg.followers and not cfg.events:  # the default is a joiner's: check it too
        from swarm.model.laws.registry import resolve
        try:
            resolve(cfg.laws.default)
        except LawError as exc:
            return "laws.default", str(exc)
    return None


#: The checks that need more than one key, in the order they run: the first problem
#: found is the one reported (cheap ones first; planning the path last but one).
SEMANTIC_CHECKS: tuple[Callable[[Config], Problem], ...] = (
    _check_length, _check_ids, _check_fault_targets, _check_places, _check_plan,
    _check_references, _check_paper)


def _semantic_checks(cfg: Config) -> Problem:
    """The first problem :data:`SEMANTIC_CHECKS` find, as (key, reason), or None."""
    for check in SEMANTIC_CHECKS:
        problem = check(cfg)
        if problem is not None:
            return problem
    return None


def parse_config(data: dict[str, Any], source: str = "<config>", laws: bool = True) -> Config:
    """Validate a parsed TOML document; raises :class:`ConfigError`. ``laws``: build every
    follower's law to check it (a run's config must; a log's, read back by the log
    tools, need not: they run no law, and its module may not be importable there)."""
    try:
        cfg = Config.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = tuple(p for p in err["loc"] if p not in ("function-after",))
        msg = err["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        if err["type"] == "missing":
            msg = "required key is missing"
        elif err["type"] == "extra_forbidden":
            msg = "unknown key"
        more = f" (and {len(exc.errors()) - 1} more problem(s))" if len(exc.errors()) > 1 else ""
        raise ConfigError(f"{source}: {_format_loc(loc)}: {msg}{more}") from None
    problem = _semantic_checks(cfg) or (
        (_check_laws(cfg) or _check_metrics(cfg)) if laws else None)
    if problem is not None:
        raise ConfigError(f"{source}: {problem[0]}: {problem[1]}")
    return cfg


def config_document(cfg: Config) -> dict[str, Any]:
    """The config as a TOML-ready document (what a run actually used)."""
    return cfg.model_dump(exclude_none=True)


def config_toml(cfg: Config) -> str:
    """The effective config as TOML text (``config.toml``, MCAP metadata, snapshots)."""
    import tomli_w

    return tomli_w.dumps(config_document(cfg))


def with_fault_overrides(cfg: Config, *, latency: float | None = None,
                         jitter: float | None = None, dropout: float | None = None,
                         seed: int | None = None, preset: str | None = None,
                         pose_noise: float | None = None) -> Config:
    """Apply ``--latency/--jitter/--dropout/--seed`` (every link) and ``--preset`` to a
    config."""
    checks = (("--latency", latency, 0.0, MAX_DELAY_S), ("--jitter", jitter, 0.0, MAX_DELAY_S),
              ("--dropout", dropout, 0.0, 1.0), ("--seed", seed, 0, math.inf),
              ("--pose-noise", pose_noise, 0.0, math.inf))
    for flag, value, lo, hi in checks:
        if value is not None and not (lo <= value <= hi):
            bound = f"between {lo} and {hi}" if hi != math.inf else f">= {lo}"
            raise ConfigError(f"{flag}: must be {bound} (got {value})")
    doc = config_document(cfg)
    faults = doc.setdefault("faults", {})
    for key, value in (("latency_s", latency), ("jitter_s", jitter), ("dropout", dropout)):
        if value is not None:
            faults[key] = float(value)
    if seed is not None:
        doc.setdefault("sim", {})["seed"] = int(seed)
    if preset is not None:
        doc["preset"] = preset
    if pose_noise is not None:
        doc.setdefault("noise", {})["pose_sigma_m"] = float(pose_noise)
    return parse_config(doc, "command line")


def with_law(cfg: Config, law: str | None, flag: str = "--law") -> Config:
    """``--law NAME``: every follower's (and scheduled joiner's) law is ``NAME``, with
    ``[laws.params]`` of it; their own ``law``/``law_params`` go."""
    if law is None:
        return cfg
    doc = config_document(cfg)
    doc.setdefault("laws", {})["default"] = law
    for f in [*doc.get("followers", []), *(e["join"] for e in doc.get("events", []))]:
        f.pop("law", None)
        f.pop("law_params", None)
    try:
        return parse_config(doc, flag)
    except ConfigError as exc:
        raise ConfigError(str(exc).replace(f"{flag}: laws.default: ", f"{flag}: ", 1)) \
            from None


def parse_assignment(text: str, flag: str = "--set") -> tuple[str, Any]:
    """``KEY=VALUE`` of ``--set``: the dotted key and the value, read as a TOML value
    (``0.9``, ``true``, ``[1, 2]``, ``"text"``), or as a string if it is none (``lphi``)."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"{flag}: expected KEY=VALUE, e.g. apf.k_att=0.9 (got {text!r})")
    try:
        return key, tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        return key, value.strip()


def _set_dotted(doc: dict[str, Any], key: str, value: Any, flag: str) -> None:
    """``doc[a][b]... = value`` for the key ``a.b...``; a number indexes a list
    (``followers.0.d``); a table on the way that is not there yet is made."""
    parts = key.split(".")
    if not all(parts):
        raise ConfigError(f"{flag}: {key!r} is no dotted key (e.g. apf.k_att)")
    node: Any = doc
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        where = ".".join(parts[:depth]) or "(top level)"
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ConfigError(f"{flag}: {key}: {where} has {len(node)} entries, "
                                  f"indexed 0..{len(node) - 1} (got {part!r})")
            index = int(part)
            if last:
                node[index] = value
            else:
                node = node[index]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        else:
            raise ConfigError(f"{flag}: {key}: {where} is a value, not a table")


def with_overrides(cfg: Config, overrides: Mapping[str, Any] | None,
                   flag: str = "--set") -> Config:
    """The config with each dotted key of ``overrides`` set to its value
    (``{"apf.k_att": 0.9, "followers.0.d": 1.5}``), validated again as a whole: an
    unknown key or a bad value is a :class:`ConfigError` naming it."""
    if not overrides:
        return cfg
    doc = config_document(cfg)
    for key, value in overrides.items():
        _set_dotted(doc, key, value, flag)
    return parse_config(doc, flag)


def load_config(path: str | Path, laws: bool = True) -> Config:
    """Read and validate a TOML config file; raises :class:`ConfigError` (``laws``: see
    :func:`parse_config`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start}: "
                          f"{exc.object[exc.start:exc.start + 1]!r})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: TOML syntax: {exc}") from None
    cfg = parse_config(data, str(path), laws)
    if cfg.name == "run" and "name" not in data:
        if not is_run_name(path.stem):
            raise ConfigError(f"{path}: name: the file's name {path.stem!r} is no run name "
                              f"({RUN_NAME_RULE}); set name = \"...\" in the file")
        cfg = cfg.model_copy(update={"name": path.stem})
    return cfg
