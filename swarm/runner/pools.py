"""Which followers share a process: ``swarm up --robots-per-process K``.

The followers the launcher starts (the config's, then its scheduled joiners', in the
config's order; ``--external`` ones left out) are cut into ⌈N/K⌉ pools of K
consecutive robots, the last one smaller if K does not divide N. Each pool is one
process (:mod:`swarm.nodes.pool`) named ``pool1``, ``pool2``, ... (its log, its pid in
``pids.json``, its reports and, under ``--secure``, its identity: docs/security.md);
a name that a robot or role of the run already has is not used (``pool_1``, ...
then). K = 1 (the default) makes no pools: every follower its own process, as before.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

from swarm.config import ConfigError

#: Names a pool never takes: every role's, the router's.
RESERVED = ("world", "planner", "recorder", "viewer", "leader", "router", "launcher")


def parse_robots_per_process(text: str) -> int:
    """``--robots-per-process``: a whole number ≥ 1."""
    try:
        per_process = int(text)
    except ValueError:
        per_process = 0
    if per_process < 1:
        raise ConfigError(f"--robots-per-process: must be a whole number >= 1 (got {text!r})")
    return per_process


def check_robots_per_process(per_process: int, in_process: bool) -> None:
    """Pools are processes: an ``--in-process`` run (every robot in one process, a batch
    law's stepped at once already) has none to share."""
    if per_process != 1 and in_process:
        raise ConfigError("--robots-per-process: a distributed run's flag (it says how "
                          "many followers share a process), not --in-process")


def plan_pools(followers: Sequence[str], per_process: int, taken: Collection[str] = ()
               ) -> dict[str, tuple[str, ...]]:
    """The pools of ``followers`` (in their order), ``per_process`` robots each: name ->
    robots; none if ``per_process`` is 1. Names avoid ``taken`` (the run's robot ids)
    and :data:`RESERVED`."""
    if per_process < 1:
        raise ValueError(f"per_process: want >= 1 (got {per_process})")
    if per_process == 1 or not followers:
        return {}
    chunks = [tuple(followers[k:k + per_process])
              for k in range(0, len(followers), per_process)]
    avoid = {*taken, *followers, *RESERVED}
    prefix = "pool"
    while any(f"{prefix}{n}" in avoid for n in range(1, len(chunks) + 1)):
        prefix += "_"
    return {f"{prefix}{n}": chunk for n, chunk in enumerate(chunks, start=1)}
