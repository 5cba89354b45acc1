"""The points a sweep's axes span, and each point's config, checked before any run.

A point's config is made as ``swarm up`` makes a run's from its flags, in the same
order: the network faults, the pose noise and the preset first, then the law, then
the config keys (``--set``), validated as a whole. So a distributed point, which is
``swarm up`` with those flags, runs exactly the config checked here. Every point is
checked before the first run starts: a value the config refuses anywhere in the grid
is one line naming it and the point, and nothing runs.
"""

from __future__ import annotations

import itertools
import json
import numbers
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from swarm.config import Config, ConfigError, with_fault_overrides, with_law, with_overrides
from swarm.runner.sweep.axes import BUILTINS, Axis, column_of

#: The columns every row has, whatever the axes: the value each run had.
FIXED_COLUMNS = ("latency_s", "jitter_s", "dropout", "pose_noise_m", "law", "preset")


@dataclass(frozen=True)
class Labels:
    """How errors name what a sweep was given: the flags on the command line, the
    arguments from Python (:data:`PYTHON_LABELS`)."""

    law: str = "--law"
    keys: str = "--set"
    seeds: str = "--seeds"
    jobs: str = "--jobs"
    run_timeout: str = "--run-timeout"
    x: str = "--x"
    out: str = "--out"


PYTHON_LABELS = Labels("axes['law']", "axes", "seeds", "jobs", "run_timeout_s", "x", "out")


@dataclass(frozen=True)
class Point:
    """One point of the grid: its index (grid order), and each axis name's value."""

    index: int
    settings: tuple[tuple[str, Any], ...]

    @property
    def values(self) -> dict[str, Any]:
        return dict(self.settings)

    def describe(self) -> str:
        """``law=lphi, apf.k_att=0.5`` (or ``the config as it is``)."""
        return ", ".join(f"{k}={cell(v)}" for k, v in self.settings) or "the config as it is"


def cell(value: Any) -> Any:
    """A value as a CSV cell or a label: numbers, strings and booleans as they are,
    anything else as its TOML text (``[1, 2]``, ``{a = 1}``)."""
    return value if isinstance(value, (bool, int, float, str)) else toml_value(value)


def toml_value(value: Any) -> str:
    """``value`` as the TOML text of one value, on one line (what ``--set`` reads back)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))  # inf, -inf and nan are TOML's spelling too
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(v)}"
                               for k, v in value.items()) + "}"
    if isinstance(value, Sequence):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise ConfigError(f"{value!r} has no TOML form")


def grid(axes: Sequence[Axis]) -> list[Point]:
    """Every combination of the axes' values, the first axis outermost."""
    points = []
    for i, combo in enumerate(itertools.product(*(a.values for a in axes))):
        settings = tuple((name, value) for axis, row in zip(axes, combo, strict=True)
                         for name, value in zip(axis.names, row, strict=True))
        points.append(Point(i, settings))
    return points


def point_config(base: Config, values: Mapping[str, Any], labels: Labels = Labels(),
                 seed: int | None = None) -> Config:
    """The config of a point: ``base`` with its values applied as ``swarm up``'s flags
    apply them (faults, noise and preset; the law; the keys)."""
    cfg = with_fault_overrides(base, latency=values.get("latency"),
                               jitter=values.get("jitter"), dropout=values.get("dropout"),
                               pose_noise=values.get("pose_noise"),
                               preset=values.get("preset"), seed=seed)
    cfg = with_law(cfg, values.get("law"), labels.law)
    keys = {k: v for k, v in values.items() if k not in BUILTINS}
    return with_overrides(cfg, keys, labels.keys)


def checked_configs(base: Config, points: Sequence[Point], labels: Labels = Labels()
                    ) -> list[Config]:
    """Every point's config; the first that the config refuses is a
    :class:`ConfigError` naming the point."""
    out = []
    for p in points:
        try:
            out.append(point_config(base, p.values, labels))
        except ConfigError as exc:
            raise ConfigError(f"{exc} (at the grid point {p.describe()})") from None
    return out


def run_columns(cfg: Config, point: Point) -> dict[str, Any]:
    """The row columns of a point: the value of each fixed column that its run has, then
    each config key of its axes (as set)."""
    laws = dict.fromkeys(f.law or cfg.laws.default for f in cfg.followers) or \
        {cfg.laws.default: None}
    fixed = {"latency_s": cfg.faults.latency_s, "jitter_s": cfg.faults.jitter_s,
             "dropout": cfg.faults.dropout, "pose_noise_m": cfg.noise.pose_sigma_m,
             "law": "+".join(laws), "preset": cfg.preset}
    keys = {column_of(k): cell(v) for k, v in point.settings if k not in BUILTINS}
    return {**fixed, **keys}


def axis_columns(axes: Sequence[Axis]) -> list[str]:
    """The columns the axes vary, in the grid's order."""
    return [column_of(n) for a in axes for n in a.names]


_UNSAFE = re.compile(r"[^A-Za-z0-9._=+-]+")
#: The short name of a built-in axis in a run's folder name (today's: lat, drop, noise).
_TAGS = {"latency": "lat", "jitter": "jit", "dropout": "drop", "pose_noise": "noise",
         "law": "", "preset": ""}


def run_name(point: Point, seed: int) -> str:
    """The folder name of a point's run: ``lat0.1-drop0-seed2``, ``lphi-apf.k_att=0.5-seed0``."""
    parts = []
    for name, value in point.settings:
        text = f"{value:g}" if isinstance(value, float) else str(cell(value))
        parts.append(f"{_TAGS[name]}{text}" if name in _TAGS else f"{name}={text}")
    name = _UNSAFE.sub("_", "-".join([*parts, f"seed{seed}"]))
    return name if len(name) <= 120 else f"p{point.index}-seed{seed}"
