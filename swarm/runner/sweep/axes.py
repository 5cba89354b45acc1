"""The axes of a sweep: a name and its values, read from a flag or checked from Python.

An axis is a built-in (:data:`BUILTINS`: the network faults, the pose noise, the
followers' law, the preset), each what the ``swarm up`` flag of that name sets, or
any key of the config by its dotted name (``apf.k_att``, ``followers.0.d``), what
``swarm up --set`` sets. Several names may move together (Python only: a tuple of
names, each value a tuple of theirs): the grid then takes their values side by side
instead of every combination.

On the command line a value list is split on the commas that are outside brackets,
braces and quotes, and each piece is read as ``--set`` reads a value (a TOML value,
else a bare string): ``--set world.bounds=[0,0,12,12],[0,0,20,20]`` is two values,
each a list.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from swarm.config import ConfigError, parse_assignment


@dataclass(frozen=True)
class Builtin:
    """A built-in axis: its CSV column, the range of its numbers (None: not a number
    axis) and the ``swarm up`` flag that sets it."""

    column: str
    bounds: tuple[float, float] | None
    flag: str


BUILTINS: dict[str, Builtin] = {
    "latency": Builtin("latency_s", (0.0, math.inf), "--latency"),
    "jitter": Builtin("jitter_s", (0.0, math.inf), "--jitter"),
    "dropout": Builtin("dropout", (0.0, 1.0), "--dropout"),
    "pose_noise": Builtin("pose_noise_m", (0.0, math.inf), "--pose-noise"),
    "law": Builtin("law", None, "--law"),
    "preset": Builtin("preset", None, "--preset"),
}
PRESETS = ("swarm", "paper")
#: The grid of a ``swarm sweep`` given no axis at all: the network grid it always ran.
DEFAULT_CLI_AXES = (("latency", "0,0.05,0.1,0.2,0.4"), ("dropout", "0,0.1,0.3"))


@dataclass(frozen=True)
class Axis:
    """What varies: one name (or several that move together) and its values, each a
    tuple over the names; ``label`` is how an error names it (``--latency``,
    ``axes['law']``)."""

    names: tuple[str, ...]
    values: tuple[tuple[Any, ...], ...]
    label: str


def column_of(name: str) -> str:
    """The CSV column of an axis: a built-in's own (``latency`` -> ``latency_s``), or
    the config key itself."""
    builtin = BUILTINS.get(name)
    return builtin.column if builtin is not None else name


# --- the command line -----------------------------------------------------------------

def split_values(text: str) -> list[str]:
    """``text`` split on its commas outside ``[]``, ``{}`` and quotes (stripped)."""
    pieces: list[str] = []
    current: list[str] = []
    depth, quote = 0, ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth = max(0, depth - 1)
        elif ch == "," and depth == 0:
            pieces.append("".join(current).strip())
            current = []
            continue
        current.append(ch)
    pieces.append("".join(current).strip())
    return pieces


def parse_list(flag: str, text: str, lo: float, hi: float) -> list[float]:
    """A comma-separated list of numbers, each in [lo, hi]."""
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"{flag}: expected comma-separated numbers (got {text!r})") from None
    if not values or any(not (lo <= v <= hi and math.isfinite(v)) for v in values):
        raise ConfigError(f"{flag}: every value must be in [{lo}, {hi}] (got {text!r})")
    return values


def parse_names(flag: str, text: str, choices: Sequence[str] | None = None) -> list[str]:
    """A comma-separated list of names (laws, presets), none empty."""
    names = [v.strip() for v in text.split(",")]
    if not text.strip() or not all(names):
        raise ConfigError(f"{flag}: expected comma-separated names (got {text!r})")
    bad = [n for n in names if choices is not None and n not in choices]
    if bad:
        raise ConfigError(f"{flag}: {bad[0]!r} is not one of {', '.join(choices or ())}")
    return names


def parse_set(text: str) -> tuple[str, list[Any]]:
    """``KEY=V1,V2,...`` of ``swarm sweep --set``: the key and its values."""
    key, sep, rest = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"--set: expected KEY=V1,V2,..., e.g. apf.k_att=0.3,0.5 "
                          f"(got {text!r})")
    pieces = split_values(rest)
    if not all(pieces):
        raise ConfigError(f"--set: {key}: an empty value in {rest!r}")
    return key, [parse_assignment(f"{key}={piece}", "--set")[1] for piece in pieces]


def cli_axis(name: str, text: str) -> Axis:
    """The axis of one flag: ``name`` a built-in's (``latency``, ``law``, ...) or
    ``set`` with ``text`` ``KEY=V1,V2,...``."""
    if name == "set":
        key, values = parse_set(text)
        return Axis((key,), tuple((v,) for v in values), f"--set {key}")
    builtin = BUILTINS[name]
    if builtin.bounds is not None:
        found = parse_list(builtin.flag, text, *builtin.bounds)
        return Axis((name,), tuple((v,) for v in found), builtin.flag)
    names = parse_names(builtin.flag, text, PRESETS if name == "preset" else None)
    return Axis((name,), tuple((n,) for n in names), builtin.flag)


def cli_axes(given: Sequence[tuple[str, str]]) -> list[Axis]:
    """The axes of ``swarm sweep``'s flags, in the order given (the defaults if none):
    a key set twice is refused."""
    axes = [cli_axis(name, text) for name, text in (given or DEFAULT_CLI_AXES)]
    check_unique(axes)
    return axes


def check_unique(axes: Sequence[Axis]) -> None:
    seen: set[str] = set()
    for axis in axes:
        for name in axis.names:
            if name in seen:
                raise ConfigError(f"{axis.label}: {name} is an axis twice")
            seen.add(name)


# --- Python -----------------------------------------------------------------------------

def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def check_value(name: str, value: Any, label: str) -> Any:
    """One value of an axis given from Python, checked as its flag would be."""
    builtin = BUILTINS.get(name)
    if builtin is None:
        return value  # a config key: the config's validation says
    if builtin.bounds is not None:
        lo, hi = builtin.bounds
        if not _is_number(value) or not (lo <= value <= hi and math.isfinite(value)):
            raise ConfigError(f"{label}: every value must be a number in [{lo}, {hi}] "
                              f"(got {value!r})")
        return float(value)
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{label}: every value must be a name (got {value!r})")
    if name == "preset" and value not in PRESETS:
        raise ConfigError(f"{label}: {value!r} is not one of {', '.join(PRESETS)}")
    return value


def _names_of(key: Any) -> tuple[str, ...]:
    names = key if isinstance(key, tuple) else (key,)
    if not names or not all(isinstance(n, str) and n for n in names):
        raise ConfigError(f"axes: a key must be an axis name or a tuple of them (got {key!r})")
    return names


def _values_of(values: Any, label: str, width: int) -> tuple[tuple[Any, ...], ...]:
    if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, Sequence) \
            or not values:
        raise ConfigError(f"{label}: needs a list of values, at least one (got {values!r})")
    if width == 1:
        return tuple((v,) for v in values)
    out = []
    for v in values:
        if isinstance(v, (str, bytes)) or not isinstance(v, Sequence) or len(v) != width:
            raise ConfigError(f"{label}: every value must be a tuple of {width} (got {v!r})")
        out.append(tuple(v))
    return tuple(out)


def api_axes(axes: Mapping[Any, Any]) -> list[Axis]:
    """The axes of ``swarm.sweep(config, axes)``: name -> values, or (names) -> tuples
    of their values; every built-in value checked as its flag checks it."""
    if not isinstance(axes, Mapping):
        raise ConfigError(f"axes: must be a mapping of axis name to values (got {axes!r})")
    out = []
    for key, values in axes.items():
        names = _names_of(key)
        label = f"axes[{key!r}]"
        rows = _values_of(values, label, len(names))
        rows = tuple(tuple(check_value(n, v, label) for n, v in zip(names, row, strict=True))
                     for row in rows)
        out.append(Axis(names, rows, label))
    check_unique(out)
    return out
