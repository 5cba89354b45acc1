"""Formation slots and the paper's error metrics.

Slot of follower i (checked against all seven of the paper's final poses):

    p_i* = p_L − d_i [cos(θ_L − φ_i), sin(θ_L − φ_i)]

so φ = 0 is straight behind the leader and, for θ_L = 0, a positive φ puts the
slot at +y. Errors (paper §III-H): the leader's distance and wrapped heading
error to its goal pose; a follower's |‖p_L − p_i‖ − d_i| and the wrapped
difference between θ_L − atan2(y_L − y_i, x_L − x_i) and φ_i.

Beyond the paper, a follower may keep formation on another follower (a chain,
``reference`` in its config): then p_L, θ_L above are its reference's pose, in
the slot and in its errors alike.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from itertools import chain
from typing import Protocol

from swarm.model.kinematics import Pose, wrap_angle

#: From how many robots :func:`robot_errors` measures the followers all at once (numpy;
#: the same errors, bit for bit): below, a loop costs less.
VECTOR_FROM_ROBOTS = 40


def formation_slot(leader: Pose, d: float, phi: float) -> tuple[float, float]:
    """The slot (x m, y m) of a follower ``d`` m and ``phi`` rad behind the leader."""
    angle = leader[2] - phi
    return leader[0] - d * math.cos(angle), leader[1] - d * math.sin(angle)


class _Clearance(Protocol):
    def distance(self, x: float, y: float) -> float: ...


def slot_refusal(goal: Pose, d: float, phi: float, bounds: tuple[float, float, float, float],
                 obstacles: _Clearance, radius: float) -> str | None:
    """Why a follower may not hold the slot (``d``, ``phi``): where the formation must
    settle, at the leader's ``goal``, the slot is off the map (``bounds``: xmin, ymin,
    xmax, ymax) or closer than ``radius`` to an obstacle cell; None if it may. The
    config's followers, a join world takes and ``swarm join --slot auto`` are held to
    it alike."""
    x, y = formation_slot(goal, d, phi)
    where = f"its slot at the leader's goal, ({x:.3g}, {y:.3g}),"
    xmin, ymin, xmax, ymax = bounds
    if not (xmin <= x <= xmax and ymin <= y <= ymax):  # NaN or inf is never inside
        return f"{where} is outside the map {list(bounds)}"
    if obstacles.distance(x, y) < radius:
        return f"{where} is inside an obstacle (closer than the robot radius {radius:g} m)"
    return None


def slot_point(d: float, phi: float) -> tuple[float, float]:
    """Where the slot (``d`` m, ``phi`` rad) lies in the leader's frame (x ahead, y to
    the left; m): :func:`formation_slot` of a leader at the origin heading along x."""
    return -d * math.cos(phi), d * math.sin(phi)


def slot_clash(d: float, phi: float, taken: Mapping[str, tuple[float, float]],
               separation_m: float) -> str | None:
    """Why a follower may not hold the slot (``d``, ``phi``) beside the slots ``taken``
    (robot -> (d m, phi rad)): it lies closer than ``separation_m`` to the leader or to
    one of them (the first such robot is named); None if it may. Two robots closer than
    the followers' repulsion range push each other away (eq. 20), so two such slots
    cannot both be held: the formation would have no rest."""
    x, y = slot_point(d, phi)
    mine = f"its slot (d = {d:g} m, phi = {phi:g} rad)"
    if math.hypot(x, y) < separation_m:
        return f"{mine} is closer than {separation_m:g} m to the leader"
    for robot, (other_d, other_phi) in taken.items():
        ox, oy = slot_point(other_d, other_phi)
        gap = math.hypot(x - ox, y - oy)
        if gap < separation_m:
            return (f"{mine} is {gap:.2f} m from {robot}'s slot (d = {other_d:g} m, phi = "
                    f"{other_phi:g} rad); slots must be {separation_m:g} m apart")
    return None


def follower_errors(leader: Pose, follower: Pose, d: float, phi: float) -> tuple[float, float]:
    """(distance error m, angle error rad) of a follower, the paper's metric."""
    dx, dy = leader[0] - follower[0], leader[1] - follower[1]
    distance_error = abs(math.hypot(dx, dy) - d)
    measured_phi = leader[2] - math.atan2(dy, dx)
    return distance_error, abs(wrap_angle(measured_phi - phi))


def leader_errors(leader: Pose, goal: Pose) -> tuple[float, float]:
    """(distance m, wrapped heading error rad) from the leader to its goal pose."""
    return (math.hypot(goal[0] - leader[0], goal[1] - leader[1]),
            abs(wrap_angle(goal[2] - leader[2])))


def robot_errors(goal: Pose, poses: Mapping[str, Pose],
                 slots: Mapping[str, tuple[float, float]],
                 references: Mapping[str, str] | None = None
                 ) -> dict[str, tuple[float, float]]:
    """The paper's (distance m, angle rad) errors of the leader and of every
    follower of ``poses`` that has a slot (d m, φ rad) in ``slots``, measured against
    its reference of ``references`` (the leader if it has none there; a follower
    whose reference is not in ``poses`` has no error)."""
    leader = poses["leader"]
    out = {"leader": leader_errors(leader, goal)}
    if len(poses) > VECTOR_FROM_ROBOTS:
        out.update(_follower_errors_all(poses, slots, references))
        return out
    for rid, pose in poses.items():
        slot = slots.get(rid)
        if rid != "leader" and slot is not None:
            ref = leader if references is None else poses.get(references.get(rid, "leader"))
            if ref is not None:
                out[rid] = follower_errors(ref, pose, slot[0], slot[1])
    return out


def _follower_errors_all(poses: Mapping[str, Pose], slots: Mapping[str, tuple[float, float]],
                         references: Mapping[str, str] | None
                         ) -> dict[str, tuple[float, float]]:
    """:func:`follower_errors` of every follower of :func:`robot_errors` at once (numpy:
    the same operations, ``math`` per element where not exactly rounded)."""
    import numpy as np

    from swarm.model import vecmath as vm

    rows, refs, d, phi = [], [], [], []
    for rid in poses:
        slot = slots.get(rid)
        if rid != "leader" and slot is not None:
            held = poses["leader"] if references is None else \
                poses.get(references.get(rid, "leader"))
            if held is not None:
                rows.append(rid)
                refs.append(held)
                d.append(slot[0])
                phi.append(slot[1])
    n = len(rows)
    me = np.fromiter(chain.from_iterable(poses[r] for r in rows), np.float64, 3 * n)
    ref = np.fromiter(chain.from_iterable(refs), np.float64, 3 * n)
    dx, dy = ref[0::3] - me[0::3], ref[1::3] - me[1::3]
    distance_error = np.abs(vm.hypot(dx, dy) - np.array(d, dtype=np.float64))
    measured_phi = ref[2::3] - vm.atan2(dy, dx)
    angle_error = np.abs(vm.wrap_angle(measured_phi - np.array(phi, dtype=np.float64)))
    return dict(zip(rows, zip(distance_error.tolist(), angle_error.tolist(), strict=True),
                    strict=True))


def reference_cycle(references: Mapping[str, str]) -> list[str] | None:
    """A cycle of followers each keeping formation on the next (``references``: id ->
    its reference), as the list of its ids from the first found, or None."""
    done: set[str] = set()
    for start in references:
        path: list[str] = []
        on_path: set[str] = set()
        robot: str | None = start
        while robot is not None and robot in references and robot not in done:
            if robot in on_path:
                return path[path.index(robot):]
            path.append(robot)
            on_path.add(robot)
            robot = references[robot]
        done |= on_path
    return None
