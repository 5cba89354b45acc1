"""``lphi``: separation–bearing (l–ψ) formation control by input–output feedback
linearization (Desai, Ostrowski & Kumar, IEEE T-RA 17(6) 2001; Das et al., IEEE
T-RA 18(5) 2002, the "SBC" controller).

The follower's point q = p + b [cos θ, sin θ] (:mod:`.pointahead`) is held at
separation l and bearing ψ from its reference, ψ measured in the reference's
frame: with r = q − p_ref, l = ‖r‖ and ψ = atan2(r_y, r_x) − θ_ref. The law
imposes the first-order error dynamics of Desai et al. (eq. 8):

    l̇ = k₁ (l_d − l),        ψ̇ = k₂ (ψ_d − ψ)

Since ṙ = l̇ e_l + l (ψ̇ + ω_ref) e_ψ, with e_l = r/l and e_ψ the unit vector a
quarter-turn ahead of it, that is the point velocity

    u = ṗ_ref + k₁ (l_d − l) e_l + l (k₂ (ψ_d − ψ) + ω_ref) e_ψ

turned into (v, ω) by the point-ahead transform (the linearization of Das et
al., eq. 5). ṗ_ref, ω_ref are estimated from the reference's observed poses
(``feedforward = false``: taken as zero). The slot (d, φ) gives l_d, ψ_d, those
of the point's target s + b [cos θ_ref, sin θ_ref] (s the slot):
l_d [cos ψ_d, sin ψ_d] = (b − d cos φ, d sin φ).

Beyond the papers: the APF's obstacle and robot repulsion added to u, its
line-of-sight guidance round walls (towards a subgoal the point is driven at
gain k₁), and the final docking onto the slot (:mod:`.pointahead`).

Parameters (defaults tuned on the paper's seven experiments, docs/laws.md):
``k1`` (s⁻¹), ``k2`` (s⁻¹), and the shared ones of :data:`.pointahead.COMMON`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from swarm.model.kinematics import wrap_angle
from swarm.model.laws.contract import Command, LawContext, Observation, check_params
from swarm.model.laws.pointahead import (
    Avoidance,
    RateAndSwirlState,
    ReferenceRate,
    check_positive,
    defaults,
    dock,
    docking,
    unicycle,
)

OWN: dict[str, Any] = {"k1": 1.0, "k2": 1.0}
POSITIVE = ("k1", "k2", "point_ahead_m", "k_dock", "heading_gain")


def lphi_velocity(q: tuple[float, float], ref: tuple[float, float, float], l_d: float,
                  psi_d: float, k1: float, k2: float,
                  rate: tuple[float, float, float]) -> tuple[float, float]:
    """u (m/s) of the point q for the l–ψ error dynamics (module docstring)."""
    rx, ry = q[0] - ref[0], q[1] - ref[1]
    sep = math.hypot(rx, ry)
    if sep < 1e-9:  # on the reference's centre: the bearing is undefined; back off
        return rate[0] - k1 * l_d * math.cos(ref[2]), rate[1] - k1 * l_d * math.sin(ref[2])
    el = (rx / sep, ry / sep)
    epsi = (-el[1], el[0])
    psi = math.atan2(ry, rx) - ref[2]
    sep_rate = k1 * (l_d - sep)
    turn = sep * (k2 * wrap_angle(psi_d - psi) + rate[2])
    return (rate[0] + sep_rate * el[0] + turn * epsi[0],
            rate[1] + sep_rate * el[1] + turn * epsi[1])


class LPhiLaw(RateAndSwirlState):
    """The l–ψ law for one follower (module docstring)."""

    def __init__(self, *, robot_id: str, params: Mapping[str, Any],
                 context: LawContext) -> None:
        p = check_params("lphi", params, defaults(context, OWN))
        check_positive("lphi", p, POSITIVE)
        self.p, self.context = p, context
        b, d, phi = p["point_ahead_m"], context.slot.d, context.slot.phi
        self.l_d = math.hypot(b - d * math.cos(phi), d * math.sin(phi))
        self.psi_d = math.atan2(d * math.sin(phi), b - d * math.cos(phi))
        self.rate = ReferenceRate()
        self.avoid = Avoidance(context, p["k_rep"], p["eps0_obstacle_m"], p["eps0_robot_m"],
                               p["swirl"], p["guidance"])

    def command(self, obs: Observation) -> Command:
        """The (v, ω) of this tick."""
        p, me, ref = self.p, obs.me, obs.reference
        rate = self.rate.update(obs) if p["feedforward"] else (0.0, 0.0, 0.0)
        slot = obs.slot
        if docking(obs, rate, p["point_ahead_m"], p["dock_radius_m"], p["dock_speed_mps"]):
            return dock(obs, self.context, p["k_dock"], p["heading_gain"])
        b = p["point_ahead_m"]
        q = (me[0] + b * math.cos(me[2]), me[1] + b * math.sin(me[2]))
        sub = self.avoid.subgoal(me, slot)
        if sub is None:
            ux, uy = lphi_velocity(q, ref, self.l_d, self.psi_d, p["k1"], p["k2"], rate)
        else:
            ux, uy = p["k1"] * (sub[0] - q[0]), p["k1"] * (sub[1] - q[1])
        return unicycle((ux, uy), self.avoid.push(obs, sub or slot), me[2], b, obs.limits)
