"""Law names to laws: built-ins, entry points of group ``swarm.laws``, ``module:attr``.

A name is looked up in that order. ``module:attr`` imports ``module`` (from
``sys.path``, then the current folder, as an app server finds its app) and takes
``attr`` (dots walk into it: ``pkg.mod:Outer.factory``). The factory is called with
keyword arguments ``robot_id``, ``params`` and, if its signature takes it (by name
or ``**kwargs``), ``context``. Whatever goes wrong is a :class:`LawError` whose
message is one line and carries the law's own words.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable, Mapping
from typing import Any

from swarm.model import plugins
from swarm.model.laws.contract import Law, LawContext, LawError
from swarm.model.plugins import one_line

#: The laws that ship with swarm: name -> "module:attr".
BUILTINS: dict[str, str] = {
    "apf": "swarm.model.laws.apf:ApfLaw",
    "lphi": "swarm.model.laws.lphi:LPhiLaw",
    "consensus": "swarm.model.laws.consensus:ConsensusLaw",
}
#: The entry-point group a package registers its laws in.
GROUP = "swarm.laws"





def load_target(target: str, name: str) -> Callable[..., Any]:
    """The object ``module:attr`` names (``name``: the law's name, for messages)."""
    return plugins.load_target(target, f"law {name!r}", LawError)


def resolve(name: str) -> Callable[..., Any]:
    """The factory a law name stands for (see the module docstring)."""
    if name in BUILTINS:
        return load_target(BUILTINS[name], name)
    found = plugins.load_entry_point(GROUP, name, f"law {name!r}", LawError)
    if found is not None:
        return found
    if ":" in name:
        return load_target(name, name)
    raise LawError(f"unknown law {name!r}: not a built-in ({', '.join(BUILTINS)}), no "
                   f"entry point of group {GROUP} is named so, and not module:attr")


def installed_laws() -> list[tuple[str, str, str]]:
    """The entry points of group ``swarm.laws``: (name, ``module:attr``, the
    distribution that declares it, or ""), by name; none is loaded."""
    return plugins.installed(GROUP)


def takes_context(factory: Callable[..., Any]) -> bool:
    """Whether ``factory``'s signature takes a ``context`` keyword (asked once a factory:
    ``inspect.signature`` for each of 10,000 followers took a second)."""
    try:
        return _takes_context(factory)
    except TypeError:  # an unhashable factory: asked each time
        return _takes_context.__wrapped__(factory)


@functools.lru_cache(maxsize=256)  # a run asks once per follower, of few factories
def _takes_context(factory: Callable[..., Any]) -> bool:
    try:
        params = inspect.signature(factory).parameters.values()
    except (TypeError, ValueError):
        return False
    return any((p.name == "context" and p.kind is not p.POSITIONAL_ONLY)
               or p.kind is p.VAR_KEYWORD for p in params)


def build_law(name: str, robot_id: str, params: Mapping[str, Any],
              context: LawContext) -> Law:
    """Build the law ``name`` for ``robot_id`` with its ``params``; a :class:`LawError`
    (the law's message in it) if it cannot be had."""
    factory = resolve(name)
    kwargs: dict[str, Any] = {"robot_id": robot_id, "params": params}
    if takes_context(factory):
        kwargs["context"] = context
    try:
        law = factory(**kwargs)
    except LawError:
        raise
    except Exception as exc:
        raise LawError(f"law {name!r} refused to be built: {type(exc).__name__}: "
                       f"{one_line(exc)}") from None
    if not callable(getattr(law, "command", None)):
        raise LawError(f"law {name!r}: its factory gave {type(law).__name__}, which has no "
                       "command(obs) method")
    return law  # type: ignore[no-any-return]  # a factory's result is Any; checked above
