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
from collections.abc import Mapping
from dataclasses import dataclass, field
from itertools import chain
from typing import Any

import numpy as np

from swarm.model import vecmath as vm
from swarm.model.kinematics import Pose
from swarm.model.snapshot import Fields, integer, number, pose
from swarm.model.tables import CommandDict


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

    def errors(self, tick: int, poses: Mapping[str, Pose],
               errors: Mapping[str, tuple[float, float]]) -> None:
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

    def applied(self, commands: Mapping[str, tuple[float, float]]) -> None:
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
        return _summary(self.band_m, self.band_rad, per_robot)


def _summary(band_m: float, band_rad: float, per_robot: dict[str, dict[str, float | None]]
             ) -> dict[str, Any]:
    """The summary of per-robot figures: and the run's time to formation, the latest
    settling time (None if any robot never settled)."""
    times = [r["settling_time_s"] for r in per_robot.values()]
    formation = None if not times or None in times else max(
        t for t in times if t is not None)
    return {"band_m": band_m, "band_rad": band_rad, "robots": per_robot,
            "time_to_formation_s": formation}


#: The running sums of every robot, one array each (robot k: the k-th robot seen).
_SUMS = ("peak_since_out_m", "iae_distance_m_s", "iae_angle_rad_s", "path_length_m",
         "control_effort", "last_x", "last_y")


@dataclass
class ArrayMetrics:
    """:class:`Metrics` as a structure of arrays, for a large swarm: one slot per robot in
    the order they were first measured (at 10,000 robots, an object per robot updated
    in a loop cost a tenth of a tick; below about 40, numpy's cost per call is more than
    the loop's). Each sum is the one :class:`Metrics` adds, term by term (``math.hypot``
    for the path, per element): the same figures, bit for bit."""

    dt_s: float
    band_m: float = 0.05
    band_rad: float = 0.05
    ids: list[str] = field(default_factory=list)
    _index: dict[str, int] = field(default_factory=dict)
    _first_tick: np.ndarray = field(default_factory=lambda: np.empty(0, np.int64))
    _ticks: np.ndarray = field(default_factory=lambda: np.empty(0, np.int64))
    _last_out_tick: np.ndarray = field(default_factory=lambda: np.empty(0, np.int64))
    _sums: dict[str, np.ndarray] = field(
        default_factory=lambda: {k: np.empty(0) for k in _SUMS})
    _rows_of: tuple[list[str], np.ndarray] | None = None  # the last ids asked, their rows
    _applied_of: tuple[list[str], np.ndarray] | None = None  # the same for applied()

    def _rows(self, tick: int, robots: list[str]) -> np.ndarray:
        """The slots of ``robots``, new ones added (first measured at ``tick``)."""
        cached = self._rows_of
        if cached is not None and cached[0] == robots:
            return cached[1]
        new = [r for r in robots if r not in self._index]
        if new:
            for r in new:
                self._index[r] = len(self.ids)
                self.ids.append(r)
            grow = len(new)
            self._first_tick = np.append(self._first_tick, np.full(grow, tick))
            self._ticks = np.append(self._ticks, np.zeros(grow, np.int64))
            self._last_out_tick = np.append(self._last_out_tick, np.full(grow, -1))
            for k in _SUMS:
                fill = np.nan if k.startswith("last_") else 0.0
                self._sums[k] = np.append(self._sums[k], np.full(grow, fill))
        rows = np.array([self._index[r] for r in robots], dtype=np.int64)
        self._rows_of = (list(robots), rows)
        return rows

    def errors(self, tick: int, poses: Mapping[str, Pose],
               errors: Mapping[str, tuple[float, float]]) -> None:
        """The true poses and the paper's errors (m, rad) of every robot at ``tick``."""
        robots = list(errors)
        n = len(robots)
        e = np.fromiter(chain.from_iterable(errors.values()), np.float64, 2 * n)
        xy = np.fromiter(chain.from_iterable(poses[r][:2] for r in robots), np.float64, 2 * n)
        self.errors_of(tick, robots, e[0::2], e[1::2], xy[0::2], xy[1::2])

    def errors_of(self, tick: int, robots: list[str], e_d: np.ndarray, e_a: np.ndarray,
                  x: np.ndarray, y: np.ndarray) -> None:
        """:meth:`errors` as arrays: the robots, their errors (m, rad) and positions (m)."""
        k = self._rows(tick, robots)
        s, dt = self._sums, self.dt_s
        self._ticks[k] += 1
        s["iae_distance_m_s"][k] += np.abs(e_d) * dt
        s["iae_angle_rad_s"][k] += np.abs(e_a) * dt
        out = (e_d > self.band_m) | (e_a > self.band_rad)
        self._last_out_tick[k[out]] = tick
        peak = s["peak_since_out_m"][k]
        s["peak_since_out_m"][k] = np.where(out, 0.0, np.where(e_d > peak, e_d, peak))
        lx, ly = s["last_x"][k], s["last_y"][k]
        moved = ~np.isnan(lx)  # (a pose is finite: NaN is "none yet")
        if moved.any():
            s["path_length_m"][k[moved]] += vm.hypot(x[moved] - lx[moved], y[moved] - ly[moved])
        s["last_x"][k], s["last_y"][k] = x, y

    def applied(self, commands: Mapping[str, tuple[float, float]]) -> None:
        """The (v m/s, ω rad/s) world applies over the next dt."""
        kept = (commands.ids, commands.v, commands.w) if isinstance(commands, CommandDict) \
            else None
        if kept is not None and self._applied_of is not None and \
                self._applied_of[0] is kept[0]:  # the robots of the last step, measured
            k, v, w = self._applied_of[1], kept[1], kept[2]
        else:
            robots = [r for r in commands if r in self._index]
            n = len(robots)
            k = np.array([self._index[r] for r in robots], dtype=np.int64)
            vw = np.fromiter(chain.from_iterable(commands[r] for r in robots), np.float64,
                             2 * n)
            v, w = vw[0::2], vw[1::2]
            if kept is not None and len(robots) == len(kept[0]):
                self._applied_of = (kept[0], k)
        self._sums["control_effort"][k] += (v * v + w * w) * self.dt_s

    def snapshot(self) -> list[list[Any]]:
        """:meth:`Metrics.snapshot`'s rows, from the arrays (``last_pose`` as [x, y, 0.0]:
        the path needs only the position, and these arrays keep no heading)."""
        sums = {name: self._sums[name].tolist() for name in _SUMS}
        first, ticks, out = (a.tolist() for a in (self._first_tick, self._ticks,
                                                  self._last_out_tick))
        return [[r, first[k], ticks[k], None if out[k] < 0 else out[k],
                 sums["peak_since_out_m"][k], sums["iae_distance_m_s"][k],
                 sums["iae_angle_rad_s"][k], sums["path_length_m"][k],
                 sums["control_effort"][k],
                 None if math.isnan(sums["last_x"][k]) else
                 [sums["last_x"][k], sums["last_y"][k], 0.0]]
                for k, r in enumerate(self.ids)]

    def restore(self, rows: Fields, name: str) -> None:
        """Take up :meth:`snapshot`'s (or :meth:`Metrics.snapshot`'s) sums again."""
        loop = Metrics(self.dt_s, self.band_m, self.band_rad)
        loop.restore(rows, name)  # each row checked as the loop checks it
        ms = list(loop.robots.values())
        self.ids = list(loop.robots)
        self._index = {r: k for k, r in enumerate(self.ids)}
        self._first_tick = np.array([m.first_tick for m in ms], np.int64)
        self._ticks = np.array([m.ticks for m in ms], np.int64)
        self._last_out_tick = np.array(
            [-1 if m.last_out_tick is None else m.last_out_tick for m in ms], np.int64)
        last = [(math.nan, math.nan) if m.last_pose is None else m.last_pose[:2] for m in ms]
        self._sums = {
            "peak_since_out_m": np.array([m.peak_since_out_m for m in ms], np.float64),
            "iae_distance_m_s": np.array([m.iae_distance_m_s for m in ms], np.float64),
            "iae_angle_rad_s": np.array([m.iae_angle_rad_s for m in ms], np.float64),
            "path_length_m": np.array([m.path_length_m for m in ms], np.float64),
            "control_effort": np.array([m.control_effort for m in ms], np.float64),
            "last_x": np.array([p[0] for p in last], np.float64),
            "last_y": np.array([p[1] for p in last], np.float64),
        }
        self._rows_of = self._applied_of = None

    def settling_time_s(self, robot: str, last_tick: int) -> float | None:
        """When ``robot`` entered the band for good (None if it was out at ``last_tick``)."""
        k = self._index[robot]
        out = int(self._last_out_tick[k])
        if out < 0:
            return int(self._first_tick[k]) * self.dt_s
        if out >= last_tick:
            return None
        return (out + 1) * self.dt_s

    def summary(self, last_tick: int) -> dict[str, Any]:
        """Per-robot figures and the run's time to formation (plain values, for JSON)."""
        per_robot: dict[str, dict[str, float | None]] = {}
        sums = {name: self._sums[name].tolist() for name in _SUMS}
        for k, robot in enumerate(self.ids):
            settled = self.settling_time_s(robot, last_tick)
            per_robot[robot] = {
                "settling_time_s": settled,
                "iae_distance_m_s": sums["iae_distance_m_s"][k],
                "iae_angle_rad_s": sums["iae_angle_rad_s"][k],
                "peak_error_after_settling_m": None if settled is None else
                sums["peak_since_out_m"][k],
                "path_length_m": sums["path_length_m"][k],
                "control_effort": sums["control_effort"][k],
            }
        return _summary(self.band_m, self.band_rad, per_robot)
