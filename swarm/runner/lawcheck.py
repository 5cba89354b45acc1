"""``swarm law check`` and ``swarm law list``: the contract check on a config's run.

The observations come from a short in-process run of the config with every
follower on the built-in default law (``apf``), so they do not depend on the law
being checked: the lockstep, the fault layer and the noise of a real run, and the
:class:`~swarm.model.laws.driver.LawDriver` that builds each tick's observation, with
the law of one follower wrapped to keep what it is handed. Then
:func:`swarm.model.laws.check.check_law` feeds them to the law under check, built
as ``swarm up CONFIG --law NAME`` builds it (``[laws.params.NAME]`` of the config).
"""

from __future__ import annotations

import dataclasses
import importlib
from dataclasses import dataclass
from pathlib import Path

from swarm.config import Config, ConfigError, load_config, to_scenario, with_law
from swarm.model.controllers import plan_for
from swarm.model.laws.check import Finding, check_law
from swarm.model.laws.contract import Command, Law, Observation
from swarm.model.laws.registry import BUILTINS, installed_laws
from swarm.model.lockstep import Lockstep, run_lockstep
from swarm.model.scenario import Scenario
from swarm.runner.inprocess import DirectIO, make_controllers

#: The config a check runs when given none: here, else beside the package (a checkout).
DEFAULT_CONFIG = Path("configs") / "exp7.toml"
#: Simulated seconds of the run whose observations the law is fed, by default.
DEFAULT_SECONDS = 5.0
#: The law every follower runs while the observations are recorded.
RECORDING_LAW = "apf"


@dataclass(frozen=True)
class CheckReport:
    """What ``swarm law check`` says: the law, the config and robot it ran on, how many
    observations the run gave that robot, and the findings."""

    law: str
    config: str
    robot: str
    seconds: float
    observations: int
    findings: list[Finding]


class _Recording:
    """A law that keeps every observation it is handed, then asks the real one."""

    def __init__(self, law: Law, into: list[Observation]) -> None:
        self.law = law
        self.into = into

    def command(self, obs: Observation) -> Command:
        """Keep ``obs``, then the wrapped law's command."""
        self.into.append(obs)
        return self.law.command(obs)


def default_config() -> Path:
    """``configs/exp7.toml`` here, else that of the checkout the package is in."""
    if DEFAULT_CONFIG.is_file():
        return DEFAULT_CONFIG
    beside = Path(__file__).resolve().parents[2] / DEFAULT_CONFIG
    if beside.is_file():
        return beside
    raise ConfigError(f"--config: no {DEFAULT_CONFIG} here: give --config FILE")


def record_observations(sc: Scenario, seed: int, robot: str, seconds: float
                        ) -> list[Observation]:
    """The observations follower ``robot``'s law is handed in the first ``seconds`` of
    simulated time of ``sc`` run in-process with seed ``seed``, tick by tick."""
    sc = dataclasses.replace(sc, max_time_s=min(sc.max_time_s, seconds))
    path = plan_for(sc)
    lockstep = Lockstep(sc, seed)
    controllers = make_controllers(sc, path, seed)
    seen: list[Observation] = []
    for c in controllers:
        if c.robot == robot and c.law is not None:
            c.law.law = _Recording(c.law.law, seen)
    run_lockstep(lockstep, DirectIO(lockstep, controllers, path, None, None, False))
    return seen


def check(law: str, config: str | None = None, robot: str | None = None,
          seconds: float = DEFAULT_SECONDS) -> CheckReport:
    """Check law ``law`` (a name as ``--law`` takes it) on ``robot`` (default the first
    follower) of ``config`` (default :func:`default_config`); a :class:`ConfigError`
    (one line) for a config, a robot or a law that cannot be had."""
    if not seconds > 0:
        raise ConfigError(f"--seconds: must be > 0 (got {seconds:g})")
    path = Path(config) if config is not None else default_config()
    cfg = load_config(path)
    recording = to_scenario(with_law(cfg, RECORDING_LAW))
    checked = to_scenario(with_law(cfg, law, flag="NAME"))
    robot = _robot(cfg, recording, robot, path)
    seen = record_observations(recording, cfg.sim.seed, robot, seconds)
    findings = check_law(recording, robot, checked.law_of(robot), seen)
    return CheckReport(law, str(path), robot, seconds, len(seen), findings)


def _robot(cfg: Config, sc: Scenario, robot: str | None, path: Path) -> str:
    followers = sc.follower_ids
    if not followers:
        raise ConfigError(f"{path}: followers: none: a law needs a follower to run on")
    if robot is None:
        return followers[0]
    if robot not in followers:
        raise ConfigError(f"--robot: {robot!r} is no follower of {path} (it has: "
                          f"{', '.join(followers)})")
    return robot


@dataclass(frozen=True)
class LawEntry:
    """A law ``swarm law list`` shows: its name, where it comes from (``built-in`` or
    ``entry point``), the ``module:attr`` it stands for and one line about it."""

    name: str
    source: str
    target: str
    summary: str


def known_laws() -> list[LawEntry]:
    """The built-in laws (with their module docstring's first line) and the entry
    points of group ``swarm.laws`` (not loaded: listing runs no code of theirs)."""
    out = []
    for name, target in BUILTINS.items():
        doc = importlib.import_module(target.partition(":")[0]).__doc__ or ""
        out.append(LawEntry(name, "built-in", target,
                            doc.strip().splitlines()[0].replace("``", "") if doc else ""))
    for name, target, dist in installed_laws():
        out.append(LawEntry(name, "entry point", target, f"from {dist}" if dist else ""))
    return out
