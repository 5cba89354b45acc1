"""The RL environment (PettingZoo ``ParallelEnv``) and policies as follower laws.

- :func:`parallel_env` / :class:`SwarmParallelEnv`: one agent per follower of a
  config; needs the ``rl`` extra (``pip install 'swarm[rl]'``: pettingzoo and
  gymnasium).
- :class:`PolicyLaw`, :func:`policy_law`: a policy on the environment's
  observation vectors, run as a follower law (``swarm up CONFIG --law
  mypkg:Policy``); numpy only, so a follower process needs no extra.
- :func:`observation_vector`, :class:`ObsLayout`: the vector both of them build.

docs/integrations.md, "RL environment".
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from swarm.env.observation import ObsLayout, observation_vector
from swarm.env.options import EnvOptions
from swarm.env.policy import PolicyLaw, policy_law

if TYPE_CHECKING:
    from swarm.env.parallel import SwarmParallelEnv, parallel_env

__all__ = ["EnvOptions", "ObsLayout", "PolicyLaw", "SwarmParallelEnv", "observation_vector",
           "parallel_env", "policy_law"]

#: What the environment needs beyond swarm's own dependencies.
EXTRA = "rl"
_NEEDS_EXTRA = ("parallel_env", "SwarmParallelEnv")


class MissingExtra(ImportError):
    """The ``rl`` extra is not installed; the message is one line naming it."""


def __getattr__(name: str) -> Any:
    if name not in _NEEDS_EXTRA:
        raise AttributeError(f"module 'swarm.env' has no attribute {name!r}")
    try:
        parallel = importlib.import_module("swarm.env.parallel")
    except ImportError as exc:
        if exc.name not in ("pettingzoo", "gymnasium") and not str(exc.name).startswith(
                ("pettingzoo.", "gymnasium.")):
            raise
        raise MissingExtra(f"swarm.env.{name} needs {exc.name}, of the {EXTRA!r} extra: "
                           f"pip install 'swarm[{EXTRA}]'") from None
    return getattr(parallel, name)
