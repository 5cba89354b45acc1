"""What the ``lphi`` and ``consensus`` laws share: a point ahead of the axle, the
reference's velocity, the APF's obstacle terms, and the final docking.

**Point ahead** (Desai, Ostrowski & Kumar 2001, §II; Das et al. 2002, eq. 2): a
unicycle's point q = p + b [cos θ, sin θ], b > 0 ahead of its axle, is fully
actuated: q̇ = u for any u when

    v = u_x cos θ + u_y sin θ,     ω = (−u_x sin θ + u_y cos θ) / b

(input–output feedback linearization). A law picks u; this gives (v, ω).

**Target of the point**: q* = s + b [cos θ_ref, sin θ_ref] (s the slot), so that a
robot heading as its reference does has its centre on the slot.

**Reference velocity** (the feedforward ṗ_ref, ω_ref of both laws): a finite
difference of the reference's observed poses between two observations (their
ticks, not the command's: under latency they are older); zero until two have come.

**Obstacle terms**: the APF's repulsion (eq. 20, with its swirl) from the cells
and the robots within ε0 of the centre, added to u, with ``[apf]``'s ``k_rep``,
ε0 and ``swirl`` unless the law's params say otherwise; and ``[apf]``'s
line-of-sight guidance: when the segment to the slot passes a cell, the point is
driven to the guide's subgoal instead.

**Docking**: the point-ahead law steers the point, not the centre, and leaves
the heading free; the run's stop rule wants the centre within the stop tolerance
and, when aligning, the reference's heading. So once the slot is within
``dock_radius_m`` and moving slower than ``dock_speed_mps``, the centre is driven
onto it (v = k_dock ρ cos e, ω = heading_gain · e folded into ±π/2: forwards or
backwards, whichever faces it), and within the stop tolerance the robot turns in
place onto its reference's heading, as the apf law's followers end.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from swarm.model.apf import _repulsion, _robot_repulsion
from swarm.model.guidance import LineOfSightGuide
from swarm.model.kinematics import Pose, wrap_angle
from swarm.model.laws.contract import Command, LawContext, LawError, Observation

#: The parameters both laws take, and their defaults ("apf": the run's [apf] value).
COMMON: dict[str, Any] = {
    "point_ahead_m": 0.3, "feedforward": True, "dock_radius_m": 0.3,
    "dock_speed_mps": 0.05, "k_dock": 1.0, "heading_gain": 2.0,
    "k_rep": "apf", "eps0_obstacle_m": "apf", "eps0_robot_m": "apf", "swirl": "apf",
    "guidance": True,
}


def defaults(context: LawContext, own: Mapping[str, Any]) -> dict[str, Any]:
    """A law's defaults: ``own`` and :data:`COMMON`, "apf" ones taken from ``[apf]``."""
    a = context.apf
    from_apf = {"k_rep": a.k_rep, "eps0_obstacle_m": a.eps0_obstacle,
                "eps0_robot_m": a.eps0_robot, "swirl": a.swirl}
    out = {**COMMON, **own}
    return {k: from_apf[k] if v == "apf" else v for k, v in out.items()}


def check_positive(law: str, params: Mapping[str, Any], names: tuple[str, ...]) -> None:
    """Each of ``names`` must be a finite number > 0 (the others ≥ 0)."""
    for key, value in params.items():
        if isinstance(value, bool) or not isinstance(value, float):
            continue
        low_ok = value > 0.0 if key in names else value >= 0.0
        if not (math.isfinite(value) and low_ok):
            bound = "> 0" if key in names else ">= 0"
            raise LawError(f"{law}: parameter {key!r} must be finite and {bound} "
                           f"(got {value!r})")


def capped(ux: float, uy: float, top: float) -> tuple[float, float]:
    """u scaled down to a norm of at most ``top`` (m/s)."""
    speed = math.hypot(ux, uy)
    return (ux * top / speed, uy * top / speed) if speed > top else (ux, uy)


def unicycle(u: tuple[float, float], push: tuple[float, float], theta: float, b: float,
             limits: tuple[float, float]) -> Command:
    """(v, ω) that moves the point b ahead at velocity u + push (the law's velocity
    and the repulsion), capped at v_max in norm; ω ≤ ω_max. (Capping u before the
    repulsion was tried: it lets the repulsion win near a cell, and a follower then
    dithered at a wall's corner in exp6.)"""
    ux, uy = capped(u[0] + push[0], u[1] + push[1], limits[0])
    c, s = math.cos(theta), math.sin(theta)
    omega = (-ux * s + uy * c) / b
    return ux * c + uy * s, math.copysign(min(abs(omega), limits[1]), omega)


class ReferenceRate:
    """ṗ_ref (m/s) and ω_ref (rad/s) by a finite difference of observed poses."""

    def __init__(self) -> None:
        self.last: tuple[int, Pose] | None = None
        self.rate = (0.0, 0.0, 0.0)

    def update(self, obs: Observation) -> tuple[float, float, float]:
        """The reference's (vx, vy, ω) from this observation and the last newer one."""
        seen, ref = obs.obs_tick, obs.reference
        last = self.last
        if last is not None and seen > last[0]:
            dt = (seen - last[0]) * obs.dt
            old = last[1]
            self.rate = ((ref[0] - old[0]) / dt, (ref[1] - old[1]) / dt,
                         wrap_angle(ref[2] - old[2]) / dt)
        if last is None or seen > last[0]:
            self.last = (seen, ref)
        return self.rate

    def state(self) -> dict[str, Any]:
        """The last observation it differenced against and the rate it gave."""
        return {"last": None if self.last is None else [self.last[0], list(self.last[1])],
                "rate": list(self.rate)}

    def restore(self, state: Mapping[str, Any]) -> None:
        """Take up :meth:`state`'s values again."""
        last = state["last"]
        self.last = None if last is None else (int(last[0]), _triple(last[1]))
        self.rate = _triple(state["rate"])


def _triple(values: Any) -> tuple[float, float, float]:
    x, y, z = values
    return float(x), float(y), float(z)


@dataclass
class Avoidance:
    """The APF's obstacle and robot terms, and the line-of-sight guide (see above)."""

    context: LawContext
    k_rep: float
    eps0_obstacle_m: float
    eps0_robot_m: float
    swirl: float
    guidance: bool

    def __post_init__(self) -> None:
        self.obstacles = self.context.obstacle_index
        self.guide: LineOfSightGuide | None = None
        self.swirl_sign: float | None = None
        if self.guidance and len(self.obstacles):
            from swarm.model.controllers import map_indexes

            self.guide = LineOfSightGuide(map_indexes(self.context.map)[1], self.obstacles,
                                          self.context.robot_radius_m)

    def subgoal(self, me: Pose, slot: tuple[float, float]) -> tuple[float, float] | None:
        """The guide's subgoal when the way to the slot passes a cell, else None."""
        if self.guide is None:
            return None
        target = self.guide.target((me[0], me[1]), slot)
        return None if target == slot else target

    def push(self, obs: Observation, towards: tuple[float, float]) -> tuple[float, float]:
        """The repulsion (eq. 20) at the centre, the swirl turned the way ``towards``
        leans (kept while any cell is within ε0, as the apf law does)."""
        me = obs.me
        x, y = me[0], me[1]
        near = self.obstacles.near(x, y, self.eps0_obstacle_m)
        fx = fy = 0.0
        if near:
            if self.swirl_sign is None:
                rx, ry = _repulsion(x, y, near, self.eps0_obstacle_m, self.k_rep)
                lean = -ry * (towards[0] - x) + rx * (towards[1] - y)
                self.swirl_sign = -1.0 if lean < 0.0 else 1.0
            fx, fy = _repulsion(x, y, near, self.eps0_obstacle_m, self.k_rep,
                                self.swirl * self.swirl_sign)
        else:
            self.swirl_sign = None
        rx, ry = _robot_repulsion(x, y, list(obs.neighbours.values()), self.eps0_robot_m,
                                  self.k_rep)
        return fx + rx, fy + ry


def dock(obs: Observation, context: LawContext, k_dock: float, heading_gain: float
         ) -> Command:
    """Drive the centre onto the slot, then turn onto the reference's heading."""
    me, slot = obs.me, obs.slot
    dx, dy = slot[0] - me[0], slot[1] - me[1]
    rho = math.hypot(dx, dy)
    w_max = obs.limits[1]
    if rho <= context.stop_tolerance_m:
        align = context.align_tolerance_rad
        err = wrap_angle(obs.reference[2] - me[2])
        if align is not None and abs(err) > align:
            return 0.0, math.copysign(min(abs(heading_gain * err), w_max), err)
        return 0.0, 0.0
    e = wrap_angle(math.atan2(dy, dx) - me[2])
    facing = e - math.pi if e > math.pi / 2 else e + math.pi if e < -math.pi / 2 else e
    v = max(-obs.limits[0], min(obs.limits[0], k_dock * rho * math.cos(e)))
    omega = heading_gain * facing
    return v, math.copysign(min(abs(omega), w_max), omega)


def docking(obs: Observation, rate: tuple[float, float, float], b: float,
            radius_m: float, speed_mps: float) -> bool:
    """Whether to dock: the slot slower than ``speed_mps`` and the centre within
    ``radius_m`` of it, or the point within that of its target (a point on its target
    leaves the centre up to 2b off the slot, and the point-ahead law still)."""
    if slot_speed(rate, obs) > speed_mps:
        return False
    me, slot, theta_ref = obs.me, obs.slot, obs.reference[2]
    if math.hypot(slot[0] - me[0], slot[1] - me[1]) <= radius_m:
        return True
    qx = me[0] + b * math.cos(me[2]) - slot[0] - b * math.cos(theta_ref)
    qy = me[1] + b * math.sin(me[2]) - slot[1] - b * math.sin(theta_ref)
    return math.hypot(qx, qy) <= radius_m


def slot_speed(rate: tuple[float, float, float], obs: Observation) -> float:
    """How fast the slot moves (m/s): ṗ_ref + ω_ref × (s − p_ref)."""
    rx, ry = obs.slot[0] - obs.reference[0], obs.slot[1] - obs.reference[1]
    return math.hypot(rate[0] - rate[2] * ry, rate[1] + rate[2] * rx)


class RateAndSwirlState:
    """The snapshot hooks (docs/laws.md) of a point-ahead law whose memory is its
    reference's rate estimate (``self.rate``, a :class:`ReferenceRate`) and its
    avoidance's swirl sign (``self.avoid``, an :class:`Avoidance`): ``lphi`` and
    ``consensus``."""

    rate: ReferenceRate
    avoid: Avoidance

    def state(self) -> dict[str, Any]:
        """What it carries from tick to tick: the rate estimate and the swirl's sign."""
        return {"rate": self.rate.state(), "swirl_sign": self.avoid.swirl_sign}

    def restore(self, state: Mapping[str, Any]) -> None:
        """Take up :meth:`state`'s values again."""
        self.rate.restore(state["rate"])
        sign = state["swirl_sign"]
        self.avoid.swirl_sign = None if sign is None else float(sign)
