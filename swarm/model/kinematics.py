"""Unicycle kinematics (paper eq. 1): ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # numpy is imported where it is used (the CLI imports this module)
    import numpy as np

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


def step_unicycles(x: np.ndarray, y: np.ndarray, theta: np.ndarray, v: np.ndarray,
                   omega: np.ndarray, dt: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`step_unicycle` of every row (arrays, m, rad, m/s, rad/s): the same
    operations row by row (:mod:`swarm.model.vecmath`), so each row is its result bit
    for bit."""
    import numpy as np

    from swarm.model import vecmath as vm

    dtheta = omega * dt
    straight = np.abs(dtheta) < _STRAIGHT_EPS
    x, y = x.copy(), y.copy()
    if straight.any():
        s = straight
        mid = theta[s] + 0.5 * dtheta[s]
        x[s] += v[s] * dt * vm.cos(mid)
        y[s] += v[s] * dt * vm.sin(mid)
    arc = ~straight
    if arc.any():
        th, dth = theta[arc], dtheta[arc]
        radius = v[arc] / omega[arc]
        x[arc] += radius * (vm.sin(th + dth) - vm.sin(th))
        y[arc] -= radius * (vm.cos(th + dth) - vm.cos(th))
    return x, y, vm.wrap_angle(theta + dtheta)
