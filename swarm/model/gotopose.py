"""The leader's go-to-pose law (Siegwart et al., paper eqs. 4, 12 and 15).

With ρ the distance to the target, γ the bearing of the target and θ_G the
target heading (eq. 4):

    α = wrap(γ − θ),  β = wrap(θ_G − γ),  v = k_ρ ρ,  ω = k_α α + k_β β

which is locally exponentially stable for k_ρ > 0, k_β < 0, k_α > k_ρ (eq. 15).

The leader visits the A* waypoints in turn and moves on once within
``waypoint_radius`` of one. Towards an intermediate waypoint only the point
matters, so the law runs with the β term off and v scaled by max(0, cos α):
the leader turns onto the segment, then drives along it, and never strays more
than about the waypoint radius from the A* polyline (whose cell-centre corners
keep 0.5 m from every obstacle). The last waypoint, the goal pose, is headed
for the same way until the leader is within ``final_approach_m`` of it; from
there the full law of eq. (12) applies. (Over a long last segment the full law
first swings away from the goal heading to arrive on it, and that swing can
clip an obstacle beside the path; a property test found such a case.)

When the goal lies behind the robot (|α| > π/2 when it is taken up) the leader
drives backwards to it, as Siegwart et al. prescribe, instead of spinning
round: tail first towards the goal point while farther than
``final_approach_m``, then with the full law (a property test found the full
law driven backwards over 8 m swinging into a cell); the direction is kept
until arrival so it cannot chatter at |α| = π/2. Once within the position tolerance of the goal, any
heading error left is removed by turning in place. Outputs are saturated at
v_max and ω_max.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from swarm.model.kinematics import Pose, wrap_angle
from swarm.model.snapshot import Fields, SnapshotError, array, number


@dataclass(frozen=True)
class GoToPoseGains:
    """The leader's law and limits.

    ``k_rho``, ``k_alpha``, ``k_beta`` (s⁻¹): the gains of eq. (12), stable under
    eq. (15); ``v_max`` (m/s), ``omega_max`` (rad/s): saturation;
    ``waypoint_radius`` (m): an A* waypoint counts as reached inside it;
    ``goal_tolerance_m``, ``goal_tolerance_rad``: arrival at the goal pose;
    ``allow_reverse``: back onto a goal that lies behind; ``final_approach_m`` (m):
    the full law (with β) only this close to the goal; ``printed``: none of these
    refinements, the law of eq. (12) as printed towards every target.
    """

    k_rho: float
    k_alpha: float
    k_beta: float
    v_max: float
    omega_max: float
    waypoint_radius: float
    goal_tolerance_m: float
    goal_tolerance_rad: float
    allow_reverse: bool = True
    final_approach_m: float = 1.0
    printed: bool = False


def eq15_violations(k_rho: float, k_alpha: float, k_beta: float) -> list[str]:
    """The conditions of eq. (15) that the gains break (empty when stable)."""
    problems = []
    if not k_rho > 0:
        problems.append(f"k_rho must be > 0 (got {k_rho})")
    if not k_beta < 0:
        problems.append(f"k_beta must be < 0 (got {k_beta})")
    if not k_alpha > k_rho:
        problems.append(f"k_alpha must be > k_rho (got k_alpha={k_alpha}, k_rho={k_rho})")
    return problems


def _saturate(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


def go_to_pose(pose: Pose, target: Pose, gains: GoToPoseGains, reverse: bool
               ) -> tuple[float, float]:
    """One evaluation of eq. (12)'s control law towards ``target``."""
    x, y, theta = pose
    gx, gy, gtheta = target
    rho = math.hypot(gx - x, gy - y)
    gamma = math.atan2(gy - y, gx - x)
    if reverse:
        # A robot driving backwards is a forward robot whose heading is θ + π.
        theta, gtheta = theta + math.pi, gtheta + math.pi
    alpha = wrap_angle(gamma - theta)
    beta = wrap_angle(gtheta - gamma)
    v = gains.k_rho * rho
    omega = gains.k_alpha * alpha + gains.k_beta * beta
    if reverse:
        v = -v
    return _saturate(v, gains.v_max), _saturate(omega, gains.omega_max)


def go_to_point(pose: Pose, target: Pose, gains: GoToPoseGains, reverse: bool = False
                ) -> tuple[float, float]:
    """Eq. (12) with k_β = 0 and v scaled by max(0, cos α): head for a waypoint
    (backwards, tail first, if ``reverse``); (v m/s, ω rad/s)."""
    x, y, theta = pose
    if reverse:  # as in go_to_pose: a forward robot whose heading is θ + π
        theta = theta + math.pi
    rho = math.hypot(target[0] - x, target[1] - y)
    alpha = wrap_angle(math.atan2(target[1] - y, target[0] - x) - theta)
    v = min(gains.k_rho * rho * max(0.0, math.cos(alpha)), gains.v_max)
    return -v if reverse else v, _saturate(gains.k_alpha * alpha, gains.omega_max)


class LeaderController:
    """Follows A* waypoints to the goal pose with :func:`go_to_pose`."""

    def __init__(self, waypoints: Sequence[Sequence[float]], goal_heading: float,
                 gains: GoToPoseGains) -> None:
        if len(waypoints) < 1:
            raise ValueError("the leader needs at least one waypoint")
        pts = [(float(p[0]), float(p[1])) for p in waypoints]
        self.waypoints = pts
        self.goal_heading = goal_heading
        self.targets = self._targets(pts, goal_heading)
        self.gains = gains
        self.index = 0
        self.reverse: bool | None = None
        self.arrived = False
        self.holding = False  # on the goal position: turning in place only

    @staticmethod
    def _targets(pts: list[tuple[float, float]], goal_heading: float) -> list[Pose]:
        """The poses it heads for: each waypoint after the first, headed along the
        path, and the goal pose last."""
        targets: list[Pose] = []
        for k in range(1, len(pts)):
            if k == len(pts) - 1:
                heading = goal_heading
            else:
                nx, ny = pts[k + 1]
                heading = math.atan2(ny - pts[k][1], nx - pts[k][0])
            targets.append((pts[k][0], pts[k][1], heading))
        if not targets:  # start == goal cell: only the final pose
            targets.append((pts[0][0], pts[0][1], goal_heading))
        return targets

    def snapshot(self) -> dict[str, Any]:
        """What it carries from tick to tick: the A* path it follows (the planner's),
        the waypoint it heads for, which way it drives, whether it holds or has
        arrived."""
        return {"waypoints": [list(p) for p in self.waypoints], "index": self.index,
                "reverse": self.reverse, "holding": self.holding, "arrived": self.arrived}

    def restore(self, state: Fields) -> None:
        """Take up :meth:`snapshot`'s state again (the goal heading is this one's)."""
        rows = state.seq("waypoints")
        if not rows:
            raise SnapshotError(f"{state.at}.waypoints", "empty: the leader needs one")
        pts = []
        for i, row in enumerate(rows):
            at = state.place("waypoints", i)
            xy = array(row, at, 2)
            pts.append((number(xy[0], f"{at}[0]"), number(xy[1], f"{at}[1]")))
        targets = self._targets(pts, self.goal_heading)
        index = state.integer("index", 0, len(targets) - 1)
        self.waypoints, self.targets, self.index = pts, targets, index
        self.reverse = state.opt_flag("reverse")
        self.holding = state.flag("holding")
        self.arrived = state.flag("arrived")

    @property
    def target(self) -> Pose:
        """The pose (x m, y m, θ rad) the leader is heading for now."""
        return self.targets[self.index]

    def goal_errors(self, pose: Pose) -> tuple[float, float]:
        """(distance m, wrapped heading error rad) from ``pose`` to the goal pose."""
        gx, gy, gtheta = self.targets[-1]
        return math.hypot(gx - pose[0], gy - pose[1]), abs(wrap_angle(gtheta - pose[2]))

    def command(self, pose: Pose) -> tuple[float, float]:
        """The (v, ω) command for the current pose; advances waypoints as reached."""
        g = self.gains
        while self.index < len(self.targets) - 1:
            tx, ty, _ = self.targets[self.index]
            if math.hypot(tx - pose[0], ty - pose[1]) > g.waypoint_radius:
                break
            self.index += 1
            self.reverse = None
        last = self.index == len(self.targets) - 1
        if g.printed:
            return self._printed(pose, last)
        if not last:
            return go_to_point(pose, self.target, g)
        return self._to_goal(pose)

    def _to_goal(self, pose: Pose) -> tuple[float, float]:
        """The command on the way to the goal pose, the last target (eqs. 4, 12)."""
        g = self.gains
        dist, heading_err = self.goal_errors(pose)
        if self.arrived:
            return 0.0, 0.0  # latched: a pose it senses with noise does not undo it
        if dist <= g.goal_tolerance_m or self.holding:
            # position reached: from now on only turn in place onto the goal heading
            # (with noisy sensing, the distance flickers round the tolerance, and the
            # full law at ρ ≈ 0 would spin the leader and its formation with it)
            self.holding = True
            if heading_err <= g.goal_tolerance_rad:
                self.arrived = True
                return 0.0, 0.0
            return 0.0, _saturate(g.k_alpha * wrap_angle(self.target[2] - pose[2]),
                                  g.omega_max)
        if self.reverse is None:
            alpha = wrap_angle(math.atan2(self.target[1] - pose[1], self.target[0] - pose[0])
                               - pose[2])
            if g.allow_reverse and abs(alpha) > math.pi / 2:
                self.reverse = True
            elif dist > g.final_approach_m:
                return go_to_point(pose, self.target, g)
            else:
                self.reverse = False
        if self.reverse and dist > g.final_approach_m:
            # backing up a long way: the point first, the full law only near the goal
            return go_to_point(pose, self.target, g, reverse=True)
        return go_to_pose(pose, self.target, g, self.reverse)

    def _printed(self, pose: Pose, last: bool) -> tuple[float, float]:
        """The law as the paper prints it (eqs. 4, 12): v = k_ρ ρ, ω = k_α α + k_β β
        towards every target, forwards only, until the goal pose is reached."""
        g = self.gains
        if last:
            dist, heading_err = self.goal_errors(pose)
            self.arrived = dist <= g.goal_tolerance_m and heading_err <= g.goal_tolerance_rad
            if self.arrived:
                return 0.0, 0.0
        return go_to_pose(pose, self.target, g, reverse=False)
