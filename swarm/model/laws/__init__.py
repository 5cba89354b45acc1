"""Follower laws: the contract, the registry, the built-ins (docs/laws.md).

A newcomer who wants a law of their own reads :mod:`.contract` (what a law is
given and returns), :mod:`.registry` (how a name finds it) and ``examples/my_law.py``.
"""

from swarm.model.laws.contract import Command, Law, LawContext, LawError, Observation
from swarm.model.laws.registry import BUILTINS, build_law

__all__ = ["BUILTINS", "Command", "Law", "LawContext", "LawError", "Observation", "build_law"]
