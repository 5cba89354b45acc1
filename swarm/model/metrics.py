"""Transient metrics of a run, from the true poses and the applied commands.

The paper reports final errors only; formation-control papers judge a
controller by how it gets there. Per robot, with e_d and e_a its paper error
(leader: distance and heading error to its goal pose; follower:
|‖p_L − p_i‖ − d_i| and the wrapped φ error) sampled at every tick k, t_k = k·dt:

- ``settling_time_s``: the first t_k from which on e_d ≤ band_m and e_a ≤ band_rad
  at every later tick (None: it left the band at the last tick, never settled);
- ``iae_distance_m_s`` = Σ_k |e_d,k| · dt and ``iae_angle_rad_s`` = Σ_k |e_a,k| · dt
  (integral of the absolute error, left rectangles, over the ticks it was in the run);
- ``peak_error_after_settling_m``: max e_d from the settling tick on (≤ band_m);
- ``path_length_m`` = Σ_k ‖p_{k+1} − p_k‖;
- ``control_effort`` = Σ_k (v_k² + ω_k²) · dt with the (v, ω) world applied (m²/s + rad²/s).

For the run: ``time_to_formation_s``, the latest settling time (None if any robot
never settled). Everything is accumulated tick by tick in O(1) per robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from swarm.model.kinematics import Pose
from swarm.model.snapshot import Fields, integer, number, pose


@dataclass
class RobotMetrics:
    """One robot's running sums (see the module docstring for the definitions)."""

    first_tick: int
    ticks: int = 0
    last_out_tick: int | None = None  # the last tick it was outside the band
    peak_since_out_m: float = 0.0
    iae_distance_m_s: float = 0.0
    iae_angle_rad_s: float = 0.0
    path_length_m: float = 0.0
    control_effort: float = 0.0
    last_pose: Pose | None = None


@dataclass
class Metrics:
    """The run's transient metrics: feed :meth:`errors` each tick, :meth:`applied` each
    step; ``band_m`` (m) and ``band_rad`` (rad) define settling; ``dt_s`` the tick."""

    dt_s: float
    band_m: float = 0.05
    band_rad: float = 0.05
    robots: dict[str, RobotMetrics] = field(default_factory=dict)

    def errors(self, tick: int, poses: dict[str, Pose],
               errors: dict[str, tuple[float, float]]) -> None:
        """The true poses and the paper's errors (m, rad) of every robot at ``tick``."""
        dt = self.dt_s
        for robot, (e_d, e_a) in errors.items():
            m = self.robots.get(robot)
            if m is None:
                m = self.robots[robot] = RobotMetrics(tick)
            m.ticks += 1
            m.iae_distance_m_s += abs(e_d) * dt
            m.iae_angle_rad_s += abs(e_a) * dt
            if e_d > self.band_m or e_a > self.band_rad:
                m.last_out_tick, m.peak_since_out_m = tick, 0.0
            else:
                m.peak_since_out_m = max(m.peak_since_out_m, e_d)
            pose = poses[robot]
            if m.last_pose is not None:
                m.path_length_m += math.hypot(pose[0] - m.last_pose[0],
                                              pose[1] - m.last_pose[1])
            m.last_pose = pose

    def snapshot(self) -> list[list[Any]]:
        """Every robot's running sums, in the order they came: ``[robot, first_tick,
        ticks, last_out_tick, peak_since_out_m, iae_distance_m_s, iae_angle_rad_s,
        path_length_m, control_effort, last_pose]``."""
        return [[r, m.first_tick, m.ticks, m.last_out_tick, m.peak_since_out_m,
                 m.iae_distance_m_s, m.iae_angle_rad_s, m.path_length_m, m.control_effort,
                 None if m.last_pose is None else list(m.last_pose)]
                for r, m in self.robots.items()]

    def restore(self, rows: Fields, name: str) -> None:
        """Take up :meth:`snapshot`'s sums again (array ``name`` of ``rows``)."""
        self.robots = {}
        for i, (robot, row) in enumerate(rows.rows(name, 10)):
            at = rows.place(name, i)
            peak, iae_d, iae_a, length, effort = (number(row[k], f"{at}[{k}]")
                                                  for k in range(4, 9))
            self.robots[robot] = RobotMetrics(
                integer(row[1], f"{at}[1]"), integer(row[2], f"{at}[2]"),
                None if row[3] is None else integer(row[3], f"{at}[3]"), peak, iae_d, iae_a,
                length, effort, None if row[9] is None else pose(row[9], f"{at}[9]"))

    def applied(self, commands: dict[str, tuple[float, float]]) -> None:
        """The (v m/s, ω rad/s) world applies over the next dt."""
        for robot, (v, omega) in commands.items():
            m = self.robots.get(robot)
            if m is not None:
                m.control_effort += (v * v + omega * omega) * self.dt_s

    def settling_time_s(self, robot: str, last_tick: int) -> float | None:
        """When ``robot`` entered the band for good (None if it was out at ``last_tick``)."""
        m = self.robots[robot]
        if m.last_out_tick is None:
            return m.first_tick * self.dt_s
        if m.last_out_tick >= last_tick:
            return None
        return (m.last_out_tick + 1) * self.dt_s

    def summary(self, last_tick: int) -> dict[str, Any]:
        """Per-robot figures and the run's time to formation (plain values, for JSON)."""
        per_robot: dict[str, dict[str, float | None]] = {}
        for robot, m in self.robots.items():
            settled = self.settling_time_s(robot, last_tick)
            per_robot[robot] = {
                "settling_time_s": settled,
                "iae_distance_m_s": m.iae_distance_m_s,
                "iae_angle_rad_s": m.iae_angle_rad_s,
                "peak_error_after_settling_m": None if settled is None else
                m.peak_since_out_m,
                "path_length_m": m.path_length_m,
                "control_effort": m.control_effort,
            }
        times = [r["settling_time_s"] for r in per_robot.values()]
        formation = None if not times or None in times else max(
            t for t in times if t is not None)
        return {"band_m": self.band_m, "band_rad": self.band_rad, "robots": per_robot,
                "time_to_formation_s": formation}
