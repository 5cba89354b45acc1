"""The followers' artificial potential field controller (paper Algorithm 1).

Attraction to the formation slot X_D (eq. 18): F_att = K_att (X_D − X_R).
Repulsion from every obstacle cell and every other robot closer than its
influence distance ε0 (eqs. 19–20, Algorithm 1 line 7):

    F_rep = K_rep Σ (1/ε_i³)(1/ε0 − 1/ε_i) (X_oi − X_R),   ε_i ≤ ε0

For an obstacle cell ε_i is the distance to the nearest point of its 1 m
square and X_oi that point (a point obstacle at the cell centre would let a
robot graze the cell's corners); for a robot, ε_i is the centre distance.
Obstacles and robots have separate ε0 (see configs/README.md for why).

Beyond the paper: a pure potential field has local minima, e.g. a slot straight
behind an obstacle cell, where attraction and repulsion cancel and the robot
stops short for good (a property test found one). ``swirl`` adds to each
obstacle's repulsion a tangential part of ``swirl`` × its magnitude, all turned
the same way round (``swirl_sign``: +1 counter-clockwise), so the robot slides
along a wall instead of stalling. The controller picks the sign when it enters
an obstacle's influence, towards the side the attraction leans to, and keeps it
until it is clear of every obstacle: a sign re-chosen each tick would flip
where the lean does and make a new stall point. ``swirl = 0`` is the paper's
field.

Command (Algorithm 1 lines 10–12): v = min(‖F_tot‖, v_max), ω the heading error
towards F_tot, saturated at ω_max. Two documented refinements, each a config
switch: ``heading_gain`` scales the heading error (Algorithm 1 uses 1 s⁻¹), and
``speed_alignment = "cosine"`` multiplies v by max(0, cos e_θ) so that a robot
whose force points behind it turns before it drives (Algorithm 1 would drive on
at v_max while turning, into whatever repels it). Within ``stop_tolerance`` of
the slot the robot stops (Algorithm 1 line 1, ρ > δ); with ``align_heading``
it then turns in place onto the leader's heading, as the paper's followers end
(their final headings are the leader's within 0.1 rad in all seven runs).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from swarm.model.kinematics import Pose, wrap_angle
from swarm.model.obstacles import NearPoint, ObstacleIndex


@dataclass(frozen=True)
class ApfParams:
    """Algorithm 1's parameters and our documented switches (configs/README.md).

    ``k_att`` (s⁻¹, eq. 18), ``k_rep`` (m³/s, eq. 20), influence distances
    ``eps0_obstacle``/``eps0_robot`` (m), limits ``v_max`` (m/s) and
    ``omega_max`` (rad/s), ``heading_gain`` (s⁻¹), ``stop_tolerance`` (m, δ of
    line 1), ``align_tolerance_rad``, ``swirl`` (dimensionless), ``guidance``:
    ``"line_of_sight"`` or ``"none"`` (Algorithm 1 as printed).
    """

    k_att: float
    k_rep: float
    eps0_obstacle: float
    eps0_robot: float
    v_max: float
    omega_max: float
    heading_gain: float
    stop_tolerance: float
    speed_alignment: str = "cosine"  # or "none" (Algorithm 1 as printed)
    align_heading: bool = True
    align_tolerance_rad: float = 0.02
    swirl: float = 1.0
    guidance: str = "line_of_sight"


def _repulsion(x: float, y: float, near: Sequence[NearPoint], eps0: float, k_rep: float,
               swirl: float = 0.0) -> tuple[float, float]:
    """Σ K_rep (1/ε³)(1/ε0 − 1/ε)(X_o − X_R) over the points within ε0 (eq. 20)."""
    fx = fy = 0.0
    for px, py, eps in near:
        if eps <= 1e-9 or eps > eps0:
            continue
        scale = k_rep / eps**3 * (1.0 / eps0 - 1.0 / eps)  # ≤ 0 inside ε0
        rx, ry = scale * (px - x), scale * (py - y)
        if swirl:  # (−ry, rx) is the repulsion turned +90°, i.e. counter-clockwise round it
            rx, ry = rx - swirl * ry, ry + swirl * rx
        fx += rx
        fy += ry
    return fx, fy


def choose_swirl_sign(pose: Pose, slot: tuple[float, float], obstacles: ObstacleIndex,
                      p: ApfParams, near: Sequence[NearPoint] | None = None) -> float | None:
    """The way round (+1 ccw, −1 cw) the attraction leans to; None if no cell is near.

    ``near``: the cells within ε0 of the robot (``obstacles.near``), if looked up already.
    """
    x, y = pose[0], pose[1]
    if near is None:
        near = obstacles.near(x, y, p.eps0_obstacle)
    if not near:
        return None
    rx, ry = _repulsion(x, y, near, p.eps0_obstacle, p.k_rep)
    lean = -ry * (slot[0] - x) + rx * (slot[1] - y)
    return -1.0 if lean < 0.0 else 1.0


def apf_force(pose: Pose, slot: tuple[float, float], obstacles: ObstacleIndex,
              others: Sequence[Sequence[float]], p: ApfParams, swirl_sign: float = 1.0,
              near: Sequence[NearPoint] | None = None) -> tuple[float, float]:
    """F_tot = F_att + F_rep (eq. 21) at the robot's position (``near``: as for
    :func:`choose_swirl_sign`)."""
    x, y = pose[0], pose[1]
    fx = p.k_att * (slot[0] - x)
    fy = p.k_att * (slot[1] - y)
    if near is None:
        near = obstacles.near(x, y, p.eps0_obstacle)
    if near:
        rx, ry = _repulsion(x, y, near, p.eps0_obstacle, p.k_rep, p.swirl * swirl_sign)
        fx, fy = fx + rx, fy + ry
    rx, ry = _robot_repulsion(x, y, others, p.eps0_robot, p.k_rep)
    return fx + rx, fy + ry


def _robot_repulsion(x: float, y: float, others: Sequence[Sequence[float]], eps0: float,
                     k_rep: float) -> tuple[float, float]:
    """:func:`_repulsion` of the other robots, ε their centre distance: the same terms
    in the same order, in one pass (a follower runs it every tick)."""
    fx = fy = 0.0
    hypot = math.hypot
    for o in others:
        dx, dy = o[0] - x, o[1] - y
        eps = hypot(dx, dy)
        if eps <= 1e-9 or eps > eps0:
            continue
        scale = k_rep / eps**3 * (1.0 / eps0 - 1.0 / eps)  # ≤ 0 inside ε0
        fx += scale * dx
        fy += scale * dy
    return fx, fy


def _saturate(omega: float, limit: float) -> float:
    return math.copysign(min(abs(omega), limit), omega)


def apf_command(pose: Pose, slot: tuple[float, float], obstacles: ObstacleIndex,
                others: Sequence[Sequence[float]], p: ApfParams, leader_heading: float = 0.0,
                swirl_sign: float = 1.0, near: Sequence[NearPoint] | None = None
                ) -> tuple[float, float]:
    """Algorithm 1: the (v, ω) command of one follower for one tick (``near``: as for
    :func:`choose_swirl_sign`)."""
    if math.hypot(slot[0] - pose[0], slot[1] - pose[1]) <= p.stop_tolerance:
        if p.align_heading:
            err = wrap_angle(leader_heading - pose[2])
            if abs(err) > p.align_tolerance_rad:
                return 0.0, _saturate(p.heading_gain * err, p.omega_max)
        return 0.0, 0.0
    fx, fy = apf_force(pose, slot, obstacles, others, p, swirl_sign, near)
    heading_error = wrap_angle(math.atan2(fy, fx) - pose[2])
    v = min(math.hypot(fx, fy), p.v_max)
    if p.speed_alignment == "cosine":
        v *= max(0.0, math.cos(heading_error))
    return v, _saturate(p.heading_gain * heading_error, p.omega_max)
