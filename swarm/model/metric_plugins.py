"""Metrics of one's own: named numbers computed from a whole run (docs/metrics.md).

A metric plug-in is named in the config (``[metrics] plugins = ["mymod:spread"]``) by
``module:attr``, an entry point of group ``swarm.metrics`` or a built-in name. It is
called once, when the run is over, with keyword arguments ``trajectory`` (a
:class:`RunTrajectory`: every tick's true poses) and ``scenario`` (the run's
:class:`~swarm.model.scenario.Scenario`), and returns a mapping of names to numbers.
World calls it (the in-process run's lockstep too), so a distributed run and an
in-process one report the same values; they go into ``event/done``, ``result.json``
(``metrics``) and the result table.

A plug-in that raises, or returns anything but a mapping of str to finite numbers,
spoils only itself: its error is reported (``metric_errors``), the run's outcome is
not changed. Two plug-ins may not give the same name: the second one's is an error.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from swarm.model import plugins
from swarm.model.formation import robot_errors
from swarm.model.scenario import Scenario

#: The entry-point group a package registers its metrics in.
GROUP = "swarm.metrics"
#: Most names one plug-in may give, and longest name (characters): what a done event
#: carries stays small.
MAX_NAMES, MAX_NAME_CHARS = 32, 64


class MetricError(Exception):
    """A metric cannot be had (unknown, not importable): one line."""


@dataclass(frozen=True)
class RunTrajectory:
    """Every tick's true poses of a run: ``poses[k, i]`` = (x m, y m, θ rad) of
    ``robot_ids[i]`` at tick ``ticks[k]`` (sim time ``times_s[k]``), NaN before a robot
    joined; ``dt_s`` the tick."""

    robot_ids: tuple[str, ...]
    ticks: npt.NDArray[np.int64]
    times_s: npt.NDArray[np.float64]
    poses: npt.NDArray[np.float64]
    dt_s: float

    def of(self, robot: str) -> npt.NDArray[np.float64]:
        """One robot's rows: ticks × (x, y, θ)."""
        return self.poses[:, self.robot_ids.index(robot)]


def formation_rms_m(*, trajectory: RunTrajectory, scenario: Scenario) -> dict[str, float]:
    """The root mean square of every follower's distance error over the run (m), the
    paper's |‖p_ref − p_i‖ − d_i| against its own reference, ticks it was in the run
    (a built-in, and an example of the contract)."""
    slots, refs = scenario.slot_map(), scenario.reference_map()
    total, count = 0.0, 0
    for k in range(len(trajectory.ticks)):
        row = trajectory.poses[k]
        poses = {r: (float(p[0]), float(p[1]), float(p[2]))
                 for r, p in zip(trajectory.robot_ids, row, strict=True) if not math.isnan(p[0])}
        for robot, (dist, _) in robot_errors(scenario.leader_goal, poses, slots, refs).items():
            if robot != "leader" and math.isfinite(dist):
                total += dist * dist
                count += 1
    return {"formation_rms_m": math.sqrt(total / count) if count else math.nan}


#: The metrics that ship with swarm: name -> the function.
BUILTINS: dict[str, Callable[..., Mapping[str, float]]] = {
    "formation_rms": formation_rms_m,
}


def resolve_metric(name: str) -> Callable[..., Any]:
    """The function a metric name stands for: a built-in, an entry point of
    ``swarm.metrics``, or ``module:attr``; a :class:`MetricError` otherwise."""
    if name in BUILTINS:
        return BUILTINS[name]
    label = f"metric {name!r}"
    found = plugins.load_entry_point(GROUP, name, label, MetricError)
    if found is not None:
        return found
    if ":" in name:
        return plugins.load_target(name, label, MetricError)
    raise MetricError(f"unknown metric {name!r}: not a built-in ({', '.join(BUILTINS)}), "
                      f"no entry point of group {GROUP} is named so, and not module:attr")


def _values_of(name: str, returned: Any) -> dict[str, float | None]:
    """A plug-in's mapping checked: str names, finite numbers (None for NaN: "not
    measured"); a :class:`MetricError` saying what is wrong otherwise."""
    if not isinstance(returned, Mapping):
        raise MetricError(f"returned {type(returned).__name__}, not a mapping of names "
                          "to numbers")
    if len(returned) > MAX_NAMES:
        raise MetricError(f"returned {len(returned)} names; at most {MAX_NAMES}")
    out: dict[str, float | None] = {}
    for key, value in returned.items():
        if type(key) is not str or not 0 < len(key) <= MAX_NAME_CHARS:
            raise MetricError(f"a name must be a str of 1..{MAX_NAME_CHARS} characters "
                              f"(got {key!r:.40})")
        if isinstance(value, bool) or not isinstance(value, int | float | np.floating |
                                                         np.integer):
            raise MetricError(f"{key}: {type(value).__name__} is not a number")
        number = float(value)
        if math.isinf(number):
            raise MetricError(f"{key}: {number} is not finite")
        out[key] = None if math.isnan(number) else number
    return out


def compute_metrics(names: Sequence[str], trajectory: RunTrajectory, scenario: Scenario
                    ) -> tuple[dict[str, float | None], dict[str, str]]:
    """Every plug-in of ``names`` on the run: (name -> value, plug-in -> its error)."""
    values: dict[str, float | None] = {}
    errors: dict[str, str] = {}
    for name in names:
        try:
            got = _values_of(name, resolve_metric(name)(trajectory=trajectory,
                                                        scenario=scenario))
            clash = sorted(set(got) & set(values))
            if clash:
                raise MetricError(f"{clash[0]!r} is another metric's name already")
        except Exception as exc:  # the plug-in's fault, whatever it is: reported, not raised
            errors[name] = f"{type(exc).__name__}: {plugins.one_line(exc)}"
            continue
        values.update(got)
    return values, errors
