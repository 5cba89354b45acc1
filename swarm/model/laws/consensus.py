"""``consensus``: consensus-based formation control (Ren & Beard, Distributed
Consensus in Multi-vehicle Cooperative Control, Springer 2008, ch. 7, formation
control with a reference: each vehicle's ξ_i = r_i − δ_i reaches consensus on the
reference's state, eq. (7.3)/(7.4) in single-integrator form).

Follower i drives ξ_i = q_i − δ_i, its estimate of its reference's position,
towards the reference's p_ref and towards its neighbours' ξ_j:

    u_i = ξ̇*_i + k_ref (p_ref − ξ_i) + k_c Σ_j (ξ_j − ξ_i)

over the neighbours j it sees (within the sensing radius) that keep formation on
the same reference (their ξ_j estimate the same point). δ_i is its offset from
the reference, the slot's, turned with the reference's heading: q_i's target is
s_i + b [cos θ_ref, sin θ_ref] (s_i the slot), so δ_i = s_i − p_ref +
b [cos θ_ref, sin θ_ref]; a neighbour's ξ_j = q_j − δ_j likewise from its slot in
``obs.formation`` and its observed pose. ξ̇*_i, the feedforward, is the velocity
of q_i's target from the reference's estimated motion, ṗ_ref + ω_ref × δ_i
(``feedforward = false``: zero). u_i moves the point q_i = p_i + b [cos θ_i,
sin θ_i] through the same point-ahead transform as ``lphi``
(:mod:`.pointahead`). A robot without neighbours of its reference is the
reference-tracking law u_i = ξ̇*_i + k_ref (p_ref − ξ_i).

Beyond the book: the APF's repulsion, line-of-sight guidance (a subgoal is
tracked at gain k_ref) and the final docking, as in ``lphi``.

Parameters (defaults in docs/laws.md): ``k_ref`` (s⁻¹), ``k_c`` (s⁻¹ per
neighbour), and the shared ones of :data:`.pointahead.COMMON`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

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

OWN: dict[str, Any] = {"k_ref": 0.6, "k_c": 0.2}
POSITIVE = ("k_ref", "point_ahead_m", "k_dock", "heading_gain")


def offset(d: float, phi: float, theta_ref: float, b: float) -> tuple[float, float]:
    """δ (m): the point's target minus the reference's position, for slot (d, φ)."""
    return (-d * math.cos(theta_ref - phi) + b * math.cos(theta_ref),
            -d * math.sin(theta_ref - phi) + b * math.sin(theta_ref))


class ConsensusLaw(RateAndSwirlState):
    """The consensus law for one follower (module docstring)."""

    def __init__(self, *, robot_id: str, params: Mapping[str, Any],
                 context: LawContext) -> None:
        p = check_params("consensus", params, defaults(context, OWN))
        check_positive("consensus", p, POSITIVE)
        self.p, self.context, self.robot_id = p, context, robot_id
        self.rate = ReferenceRate()
        self.avoid = Avoidance(context, p["k_rep"], p["eps0_obstacle_m"], p["eps0_robot_m"],
                               p["swirl"], p["guidance"])

    def consensus(self, obs: Observation, xi: tuple[float, float]) -> tuple[float, float]:
        """Σ_j (ξ_j − ξ_i) over the neighbours that share its reference."""
        b, ref_id, theta_ref = self.p["point_ahead_m"], obs.reference_id, obs.reference[2]
        formation = obs.formation
        sx = sy = 0.0
        for robot, pose in obs.neighbours.items():
            slot = formation.get(robot)
            if slot is None or slot.reference != ref_id:
                continue
            ox, oy = offset(slot.d, slot.phi, theta_ref, b)
            sx += pose[0] + b * math.cos(pose[2]) - ox - xi[0]
            sy += pose[1] + b * math.sin(pose[2]) - oy - xi[1]
        return sx, sy

    def command(self, obs: Observation) -> Command:
        """The (v, ω) of this tick."""
        p, me, ref = self.p, obs.me, obs.reference
        rate = self.rate.update(obs) if p["feedforward"] else (0.0, 0.0, 0.0)
        slot = obs.slot
        if docking(obs, rate, p["point_ahead_m"], p["dock_radius_m"], p["dock_speed_mps"]):
            return dock(obs, self.context, p["k_dock"], p["heading_gain"])
        b, k_ref = p["point_ahead_m"], p["k_ref"]
        q = (me[0] + b * math.cos(me[2]), me[1] + b * math.sin(me[2]))
        ox, oy = offset(obs.d, obs.phi, ref[2], b)
        sub = self.avoid.subgoal(me, slot)
        if sub is None:
            xi = (q[0] - ox, q[1] - oy)
            cx, cy = self.consensus(obs, xi) if p["k_c"] else (0.0, 0.0)
            ux = rate[0] - rate[2] * oy + k_ref * (ref[0] - xi[0]) + p["k_c"] * cx
            uy = rate[1] + rate[2] * ox + k_ref * (ref[1] - xi[1]) + p["k_c"] * cy
        else:
            ux, uy = k_ref * (sub[0] - q[0]), k_ref * (sub[1] - q[1])
        return unicycle((ux, uy), self.avoid.push(obs, sub or slot), me[2], b, obs.limits)
