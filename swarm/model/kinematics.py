"""Unicycle kinematics (paper eq. 1): ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω."""

from __future__ import annotations

import math

Pose = tuple[float, float, float]

#: Below this |ω·dt| the arc is integrated as a straight line (the exact arc
#: formula divides by ω and loses precision as ω → 0).
_STRAIGHT_EPS = 1e-9


def wrap_angle(angle: float) -> float:
    """Wrap an angle to [-π, π)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def step_unicycle(pose: Pose, v: float, omega: float, dt: float) -> Pose:
    """Integrate eq. (1) exactly over ``dt`` for constant (v, ω).

    A constant command drives the robot along a circular arc of radius v/ω;
    the closed form below is that arc, so the integrator has no step-size
    error (only the zero-order hold of the command between ticks).
    """
    x, y, theta = pose
    dtheta = omega * dt
    if abs(dtheta) < _STRAIGHT_EPS:
        mid = theta + 0.5 * dtheta
        x += v * dt * math.cos(mid)
        y += v * dt * math.sin(mid)
    else:
        radius = v / omega
        x += radius * (math.sin(theta + dtheta) - math.sin(theta))
        y -= radius * (math.cos(theta + dtheta) - math.cos(theta))
    return (x, y, wrap_angle(theta + dtheta))
