"""Finding user code by name: ``module:attr``, or an entry point of a group.

Laws (:mod:`swarm.model.laws.registry`) and metrics (:mod:`swarm.model.metric_plugins`)
are found alike: ``module:attr`` imports ``module`` (from ``sys.path``, then the
current folder, as an app server finds its app) and takes ``attr`` (dots walk into
it: ``pkg.mod:Outer.factory``); an entry point of the kind's group is loaded by its
name. Whatever goes wrong is an exception of the caller's type whose message is one
line, names the plug-in (``law 'x'``, ``metric 'y'``) and carries the plug-in's own
words.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any


def one_line(exc: BaseException) -> str:
    """``exc``'s message on one line, at most 300 characters."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 300 else text[:297] + "..."


def import_module(module: str) -> Any:
    """``module``, from ``sys.path`` or else the current folder."""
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


def load_target(target: str, label: str, error: type[Exception]) -> Callable[..., Any]:
    """The callable ``module:attr`` names; ``label`` (``law 'x'``) heads any ``error``."""
    module, _, attr = target.partition(":")
    if not module or not attr:
        raise error(f"{label}: want module:attr (got {target!r})")
    try:
        obj = import_module(module)
    except Exception as exc:  # any import error of the plug-in's module is the plug-in's
        raise error(f"{label}: cannot import {module}: "
                    f"{type(exc).__name__}: {one_line(exc)}") from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise error(f"{label}: {module} has no {attr}") from None
    if not callable(obj):
        raise error(f"{label}: {target} is not a class or function")
    return obj  # type: ignore[no-any-return]  # callable() narrows to a bare Callable


def load_entry_point(group: str, name: str, label: str, error: type[Exception]
                     ) -> Callable[..., Any] | None:
    """The entry point ``name`` of ``group``, loaded; None if no entry point has it."""
    found = [ep for ep in entry_points(group=group) if ep.name == name]
    if not found:
        return None
    try:
        return found[0].load()  # type: ignore[no-any-return]  # an entry point is Any
    except Exception as exc:
        raise error(f"{label}: entry point {found[0].value} cannot be loaded: "
                    f"{type(exc).__name__}: {one_line(exc)}") from None


def installed(group: str) -> list[tuple[str, str, str]]:
    """The entry points of ``group``: (name, ``module:attr``, the distribution that
    declares it, or ""), by name; none is loaded."""
    found = []
    for ep in entry_points(group=group):
        dist = getattr(ep, "dist", None)
        found.append((ep.name, ep.value, str(getattr(dist, "name", "") or "")))
    return sorted(found)
