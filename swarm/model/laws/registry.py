"""Law names to laws: built-ins, entry points of group ``swarm.laws``, ``module:attr``.

A name is looked up in that order. ``module:attr`` imports ``module`` (from
``sys.path``, then the current folder, as an app server finds its app) and takes
``attr`` (dots walk into it: ``pkg.mod:Outer.factory``). The factory is called with
keyword arguments ``robot_id``, ``params`` and, if its signature takes it (by name
or ``**kwargs``), ``context``. Whatever goes wrong is a :class:`LawError` whose
message is one line and carries the law's own words.
"""

from __future__ import annotations

import importlib
import inspect
import os
import sys
from collections.abc import Callable, Mapping
from importlib.metadata import entry_points
from typing import Any

from swarm.model.laws.contract import Law, LawContext, LawError

#: The laws that ship with swarm: name -> "module:attr".
BUILTINS: dict[str, str] = {
    "apf": "swarm.model.laws.apf:ApfLaw",
    "lphi": "swarm.model.laws.lphi:LPhiLaw",
    "consensus": "swarm.model.laws.consensus:ConsensusLaw",
}
#: The entry-point group a package registers its laws in.
GROUP = "swarm.laws"


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 300 else text[:297] + "..."


def _import(module: str) -> Any:
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name != module.split(".")[0] and exc.name != module:
            raise  # a module it imports is missing: its own error
        here = os.getcwd()
        if here in sys.path:
            raise
        sys.path.append(here)
        try:
            return importlib.import_module(module)
        finally:
            sys.path.remove(here)


def load_target(target: str, name: str) -> Callable[..., Any]:
    """The object ``module:attr`` names (``name``: the law's name, for messages)."""
    module, _, attr = target.partition(":")
    if not module or not attr:
        raise LawError(f"law {name!r}: want module:attr (got {target!r})")
    try:
        obj = _import(module)
    except Exception as exc:  # any import error of the law's module is the law's
        raise LawError(f"law {name!r}: cannot import {module}: "
                       f"{type(exc).__name__}: {_one_line(exc)}") from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise LawError(f"law {name!r}: {module} has no {attr}") from None
    if not callable(obj):
        raise LawError(f"law {name!r}: {target} is not a class or function")
    return obj  # type: ignore[no-any-return]


def resolve(name: str) -> Callable[..., Any]:
    """The factory a law name stands for (see the module docstring)."""
    if name in BUILTINS:
        return load_target(BUILTINS[name], name)
    found = [ep for ep in entry_points(group=GROUP) if ep.name == name]
    if found:
        try:
            return found[0].load()  # type: ignore[no-any-return]
        except Exception as exc:
            raise LawError(f"law {name!r}: entry point {found[0].value} cannot be loaded: "
                           f"{type(exc).__name__}: {_one_line(exc)}") from None
    if ":" in name:
        return load_target(name, name)
    raise LawError(f"unknown law {name!r}: not a built-in ({', '.join(BUILTINS)}), no "
                   f"entry point of group {GROUP} is named so, and not module:attr")


def installed_laws() -> list[tuple[str, str, str]]:
    """The entry points of group ``swarm.laws``: (name, ``module:attr``, the
    distribution that declares it, or ""), by name; none is loaded."""
    found = []
    for ep in entry_points(group=GROUP):
        dist = getattr(ep, "dist", None)
        found.append((ep.name, ep.value, str(getattr(dist, "name", "") or "")))
    return sorted(found)


def takes_context(factory: Callable[..., Any]) -> bool:
    """Whether ``factory``'s signature takes a ``context`` keyword."""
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
                       f"{_one_line(exc)}") from None
    if not callable(getattr(law, "command", None)):
        raise LawError(f"law {name!r}: its factory gave {type(law).__name__}, which has no "
                       "command(obs) method")
    return law  # type: ignore[no-any-return]
