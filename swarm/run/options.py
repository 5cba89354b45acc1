"""The typed options of ``swarm up`` (the command line builds them; the run reads them)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from swarm.config import ConfigError


@dataclass(frozen=True)
class UpOptions:
    """How to run a config.

    ``rate``: real-time factor (None: as fast as the lockstep allows);
    ``connect``: an existing router instead of the embedded one, which listens
    on ``listen`` (default: a free port on 127.0.0.1); ``hold_open_s``: the run
    does not end before this simulated time (for joins); ``restart``: restart a
    controller or the planner that dies (at most MAX_RESTARTS times each).
    """

    config_path: str
    in_process: bool = False
    out: str | None = None
    rate: float | None = None
    connect: str | None = None
    listen: str | None = None
    record: bool = True
    hold_open_s: float = 0.0
    restart: bool = False


def parse_rate(text: str) -> float | None:
    """``--rate``: ``max`` (None) or a number > 0."""
    if text == "max":
        return None
    try:
        rate = float(text)
    except ValueError:
        rate = -1.0
    if not rate > 0 or not math.isfinite(rate):
        raise ConfigError(f"--rate: must be 'max' or a number > 0 (got {text!r})")
    return rate


def parse_restart(text: str) -> bool:
    """``--restart``: ``no`` or ``on-failure``."""
    if text not in ("no", "on-failure"):
        raise ConfigError(f"--restart: must be 'no' or 'on-failure' (got {text!r})")
    return text == "on-failure"


def parse_hold_open(value: float) -> float:
    """``--wait-for-joins``: simulated seconds >= 0."""
    if not value >= 0:
        raise ConfigError(f"--wait-for-joins: must be >= 0 (got {value})")
    return value
