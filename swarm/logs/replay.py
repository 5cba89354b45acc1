"""``swarm replay FILE --robot ID``: one robot's controller run again on what it observed.

What the log gives the model's replay (:mod:`swarm.model.replay`): the run's
effective config and seed (the log's metadata), the robot's slot (the config's, a
scheduled join's, or for one that joined by hand its ``event/join``), the leader's
A* path (``path/leader``), every clock in order (each holds every robot's pose of
its tick: what the controller was handed), and every command the robot sent, from
either layout: its ``cmd/<robot>`` channel, or its entries of the per-tick ``cmds``
batches of a run logged per tick. Every payload goes through the bus's own decoders
(:mod:`swarm.bus.messages`), as a node's would; one they refuse is a log that is not
a run's, one line.

A robot that joined by hand ran the run's ``[laws] default`` unless its joiner was
given ``--law``, which the log does not say: replay it with that ``--law`` too.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from swarm.bus.messages import (
    CmdMsg,
    Rejected,
    decode_clock,
    decode_cmd,
    decode_cmds,
    decode_event,
    decode_path,
)
from swarm.config import Config, law_spec, to_scenario
from swarm.logs.export.table import check_schema
from swarm.logs.reader import RunLog, require_summary
from swarm.model.laws.contract import LawError
from swarm.model.replay import Clock, Comparison, Sent, compare, replay, replay_controller
from swarm.model.scenario import LawSpec, Scenario, Slot


@dataclass(frozen=True)
class Replayed:
    """A replay of ``robot`` from the log at ``path``: the law it ran (``law``: its
    name; ``what_if``: another than the run's), the seed, the ticks and times its
    clocks spanned, how it came into the run, and the :class:`Comparison`."""

    path: Path
    robot: str
    law: str
    what_if: bool
    seed: int
    joined: str  # "config", "scheduled join", "join by hand"
    first_tick: int
    last_tick: int
    comparison: Comparison


def replay_log(path: Path, robot: str, law: str | None = None) -> Replayed:
    """Replay ``robot`` of the log at ``path`` (with law ``law`` instead of its own);
    ValueError, one line, for a log that cannot be replayed or a robot it does not hold."""
    with RunLog(path) as log:
        require_summary(log)
        cfg = log.config()
        if cfg is None:
            raise ValueError(f"{path}: the log has no config in its metadata: not a run's "
                             "log, or one written without it")
        check_schema(log)
        sc = to_scenario(cfg)
        clock_topic = log.topic("clock")
        if clock_topic is None:
            raise ValueError(f"{path}: the log has no clock channel: nothing to replay")
        robots = _robots(log, clock_topic)
        if robot not in robots:
            raise ValueError(f"--robot: {robot!r} is not in {path} (its robots: "
                             f"{', '.join(robots)})")
        slot, joined = _slot(log, sc, robot)
        spec = None if law is None else law_spec(cfg, law, {})
        if robot == "leader" and spec is not None:
            raise ValueError("--law: the leader runs no follower law (its go-to-pose "
                             "controller is replayed as it was)")
        seed = _seed(log, cfg)
        try:
            controller = replay_controller(sc, robot, seed, _path(log, sc), slot, spec)
        except LawError as exc:
            raise ValueError(f"--law: {exc}" if law is not None else
                             f"{path}: {robot}'s law: {exc}") from None
        logged = _commands(log, robot)
        try:
            comparison = compare(logged, replay(controller, _clocks(log, clock_topic)))
        except Rejected as exc:
            raise ValueError(f"{path}: {exc}") from None
        ticks = [s.tick for s, _ in comparison.pairs] or [-1]
    return Replayed(path, robot, _law_name(sc, robot, spec), spec is not None, seed,
                    joined, ticks[0], ticks[-1], comparison)


def _law_name(sc: Scenario, robot: str, spec: LawSpec | None) -> str:
    if robot == "leader":
        return "go-to-pose"
    return (spec or sc.law_of(robot)).name  # one joined by hand: the default law


def _robots(log: RunLog, clock_topic: str) -> list[str]:
    """Every robot of the log's clocks, the leader first, then in order of arrival:
    the first clock and the joins (no clock need be read beyond them)."""
    first = next(log.messages([clock_topic]), None)
    found = [] if first is None else list(_decoded_clock(log, first.data)[2])
    join = log.topic("event/join")
    for m in log.messages([join] if join else []):
        robot = _join_body(log, m.data)[0]
        if robot not in found:
            found.append(robot)
    return sorted(found, key=lambda r: r != "leader")


def _slot(log: RunLog, sc: Scenario, robot: str) -> tuple[Slot | None, str]:
    """The slot to build ``robot``'s controller with (None: the scenario's) and how it
    came into the run."""
    if robot == "leader" or robot in sc.follower_ids:
        return None, "config"
    if robot in sc.scheduled_join_ids:
        return None, "scheduled join"
    join = log.topic("event/join")
    for m in log.messages([join] if join else []):
        who, d, phi = _join_body(log, m.data)
        if who == robot:  # one joined by hand keeps formation on the leader
            return Slot(d, phi), "join by hand"
    raise ValueError(f"--robot: {robot!r} of {log.path} has no slot: neither its config "
                     "nor a join event gives one")


def _join_body(log: RunLog, data: bytes) -> tuple[str, float, float]:
    """(robot, d m, φ rad) of an ``event/join``."""
    try:
        body = decode_event(data, "join").body
        robot, d, phi = body["robot"], body["d"], body["phi"]
    except (Rejected, KeyError) as exc:
        raise ValueError(f"{log.path}: an event/join that is no join's ({exc})") from None
    d_m, phi_rad = _finite(d), _finite(phi)
    if not isinstance(robot, str) or d_m is None or phi_rad is None:
        raise ValueError(f"{log.path}: an event/join without a robot, d and phi")
    return robot, d_m, phi_rad


def _finite(value: object) -> float | None:
    """``value`` as a finite float, if it is a finite number (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def _seed(log: RunLog, cfg: Config) -> int:
    """The run's seed: the log's metadata's (what the run used), else the config's."""
    text = log.metadata().get("swarm", {}).get("seed")
    if text is None:
        return cfg.sim.seed
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"{log.path}: metadata swarm.seed: {text!r} is no seed") from None


def _path(log: RunLog, sc: Scenario) -> list[tuple[float, float]]:
    """The planner's path as the run logged it; planned again from the config (the
    planner is deterministic) if the log holds none."""
    found = log.last("path/leader")
    if found is None:
        from swarm.model.controllers import plan_for
        return plan_for(sc)
    try:
        return list(decode_path(found.data, "leader").points)
    except Rejected as exc:
        raise ValueError(f"{log.path}: {exc}") from None


def _decoded_clock(log: RunLog, data: bytes) -> Clock:
    try:
        clock = decode_clock(data)
    except Rejected as exc:
        raise ValueError(f"{log.path}: {exc}") from None
    return clock.tick, clock.t, clock.poses


def _clocks(log: RunLog, topic: str) -> Iterator[Clock]:
    """Every clock of the log in order, decoded as a controller decodes it."""
    for m in log.messages([topic]):
        yield _decoded_clock(log, m.data)


def _commands(log: RunLog, robot: str) -> dict[int, Sent]:
    """Every command ``robot`` sent, by tick, from either log layout (the first of a
    tick, should a log hold two)."""
    out: dict[int, Sent] = {}
    try:
        own = log.topic(f"cmd/{robot}")
        for m in log.messages([own] if own else []):
            _keep(out, decode_cmd(m.data, robot, math.inf, math.inf))
        batched = log.topic("cmds")
        for m in log.messages([batched] if batched else []):
            for who, data in decode_cmds(m.data).cmds:
                if who == robot:
                    _keep(out, decode_cmd(data, robot, math.inf, math.inf))
    except Rejected as exc:
        raise ValueError(f"{log.path}: {exc}") from None
    return out


def _keep(out: dict[int, Sent], cmd: CmdMsg) -> None:
    rx = None if cmd.rx is None else (cmd.rx.dropped, cmd.rx.delay)
    fault = None if cmd.law_fault is None else (cmd.law_fault.law, cmd.law_fault.reason)
    out.setdefault(cmd.tick, Sent(cmd.tick, cmd.t, cmd.v_lin, cmd.omega, cmd.obs_tick, rx,
                                  fault))
