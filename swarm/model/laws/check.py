"""The contract check a user runs on a law (``swarm law check``, docs/laws.md).

As PettingZoo ships ``parallel_api_test`` for an environment, this feeds a law the
observations one follower had in a short run and says what breaks the contract
(:mod:`.contract`), each in one line: a field it reads that an observation has not,
an exception, a return that is no (v, ω), a command that is not finite, two
instances fed the same observations that answer differently (hidden randomness, or
state shared between instances), a third one built after those ran that answers
otherwise (state that outlives an instance), a fourth one restored from the first's
``state()`` halfway that answers otherwise (the snapshot hooks miss some of its
memory: a fork of a run of it would go on otherwise than the run), and what a call
costs against the tick and ``sim.tick_deadline_s``.

The instances are built as a run builds them (:func:`~swarm.model.runtime.follower_driver`:
the same robot id, params and context) and fed as the driver feeds them: each one
until its first fault, after which a run never calls it again. Why two instances
side by side and a third after: in an in-process run every follower's instance
lives in one process, in a distributed one each in its own; a law whose answers
depend on that is not deterministic across the two. The observations come from the
caller (``swarm.runner.lawcheck`` records them from an in-process run).
"""

from __future__ import annotations

import os
import statistics
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field

from swarm.model.laws.contract import Law, LawError, Observation
from swarm.model.laws.driver import command_refusal
from swarm.model.runtime import follower_driver
from swarm.model.scenario import LawSpec, Scenario
from swarm.model.snapshot import plain

#: The checks, in the order they are reported: name -> what each asks of the law.
CHECKS: dict[str, str] = {
    "builds": "built as a run builds it",
    "fields": "reads only fields an observation has",
    "raises": "raises no exception",
    "returns": "returns (v, omega), two numbers",
    "finite": "its commands are finite",
    "agrees": "two instances, same observations: same commands",
    "fresh": "a third, built after they ran: same commands",
    "restores": "a fourth, restored from the first's state() halfway: same commands after",
    "cost": "wall time per call",
}
#: An observation's fields and methods, for a finding that names one it has not.
OBSERVATION_FIELDS = (*Observation._fields, "neighbours", "obstacles", "near_poses()")
#: Wall time (s) the calls of one check may take in all; a law slower than that is
#: fed fewer observations (and says so).
BUDGET_S = 20.0


@dataclass(frozen=True)
class Finding:
    """One check's verdict: ``name`` (a key of :data:`CHECKS`), ``ok`` (None: it could
    not be checked, e.g. no call returned) and one line of ``detail``."""

    name: str
    ok: bool | None
    detail: str


@dataclass
class _Call:
    tick: int
    out: object
    error: BaseException | None
    took_s: float
    refusal: str | None = None  # why the driver refuses ``out`` (None: it takes it)


@dataclass
class _Instance:
    law: Law
    deadline_s: float
    calls: list[_Call] = field(default_factory=list)
    faulted: bool = False

    def call(self, obs: Observation) -> float:
        """Feed ``obs`` as the driver does; the call's wall time (s)."""
        start = time.perf_counter()
        try:
            out: object = self.law.command(_fresh(obs))
            error = None
        except Exception as exc:  # the law's, reported
            out, error = None, exc
        took = time.perf_counter() - start
        refusal = None if error is not None else command_refusal(out)
        self.calls.append(_Call(obs.tick, out, error, took, refusal))
        self.faulted = error is not None or refusal is not None or took > self.deadline_s
        return took


def _fresh(obs: Observation) -> Observation:
    """A copy of ``obs`` of its own (its lazily computed fields, its poses): nothing
    one instance does to what it was given reaches another."""
    items = list(tuple.__iter__(obs))
    items = [dict(x) if type(x) is dict else x for x in items]
    return tuple.__new__(Observation, items)


def _where(exc: BaseException) -> str:
    """``file.py:line in function`` of the frame that raised ``exc``."""
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return ""
    last = frames[-1]
    return f" ({os.path.basename(last.filename)}:{last.lineno} in {last.name})"


def _shown(out: object) -> str:
    if isinstance(out, (tuple, list)) and len(out) == 2 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in out):
        return f"({float(out[0]):.6g}, {float(out[1]):.6g})"
    text = repr(out)
    return text if len(text) <= 60 else text[:57] + "..."


def _key(call: _Call) -> object:
    """What two calls must share to agree: the exception, or the value bit for bit."""
    if call.error is not None:
        return ("raised", type(call.error).__name__, str(call.error))
    out = call.out
    if isinstance(out, (tuple, list)):
        return (type(out).__name__, *(float(x).hex() if isinstance(x, (int, float))
                                      else repr(x) for x in out))
    return repr(out)


def check_law(sc: Scenario, robot: str, spec: LawSpec, observations: Sequence[Observation],
              budget_s: float = BUDGET_S) -> list[Finding]:
    """The findings of :data:`CHECKS` for law ``spec`` on follower ``robot`` of ``sc``,
    fed ``observations`` (that follower's, tick by tick). A law that cannot be built
    is no finding but a :class:`LawError` (bad input, as for a run)."""
    build = follower_driver(sc, robot, law=spec)
    first = _Instance(build.law, sc.tick_deadline_s)
    second = _Instance(follower_driver(sc, robot, law=spec).law, sc.tick_deadline_s)
    spent = 0.0
    fed = 0
    half = len(observations) // 2
    state: object = _NO_STATE
    for k, obs in enumerate(observations):
        if spent > budget_s or (first.faulted and second.faulted):
            break
        fed += 1
        if k == half and not first.faulted:
            state = _state_of(first.law)  # before the call: what a snapshot takes
        for inst in (first, second):
            if not inst.faulted:
                spent += inst.call(obs)
    third: _Instance | None = None
    try:
        third = _Instance(follower_driver(sc, robot, law=spec).law, sc.tick_deadline_s)
    except LawError as exc:
        third_error = str(exc)
    else:
        third_error = ""
        for obs in observations[:fed]:
            if third.faulted or spent > budget_s * 1.5:  # its share: half the two's
                break
            spent += third.call(obs)
    law = type(first.law)
    found = [Finding("builds", True, f"{law.__module__}.{law.__qualname__} for {robot}, "
                     f"params {dict(spec.params)}")]
    found += _errors(first.calls + second.calls)
    found += _returns(first.calls + second.calls)
    found.append(_agree(first.calls, second.calls))
    found.append(Finding("fresh", False, f"a third instance could not be built after two "
                         f"ran: {third_error}") if third is None else _fresh_agrees(first, third))
    found.append(_restores(sc, robot, spec, first, state, observations[half:fed], half))
    found.append(_cost([c for i in (first, second, third) if i for c in i.calls],
                       sc.dt_s, sc.tick_deadline_s, fed, len(observations),
                       budget_s if spent > budget_s else None))
    return found


#: No ``state()`` was taken (the law had faulted, or fewer observations were fed).
_NO_STATE = object()


def _state_of(law: Law) -> object:
    """``law.state()`` as a snapshot carries it (plain values), None if it has no hooks,
    or the :class:`SnapshotError` / exception that taking it raised."""
    take = getattr(law, "state", None)
    if not callable(take) or not callable(getattr(law, "restore", None)):
        return None
    try:
        return plain(take(), "state()")
    except Exception as exc:  # the law's, reported
        return exc


def _restores(sc: Scenario, robot: str, spec: LawSpec, first: _Instance, state: object,
              rest: Sequence[Observation], half: int) -> Finding:
    """``restores``: a fourth instance, restored from the first's ``state()`` taken
    before tick ``half`` (or, for a law without the hooks, built afresh), fed the
    observations from there: the first's commands? (module docstring)."""
    if state is _NO_STATE or not rest:
        return Finding("restores", None, f"no state() taken: the first faulted before tick "
                       f"{half}, or the check's time ran out")
    if isinstance(state, Exception):
        return Finding("restores", False, f"tick {half}: state() gave no snapshot: "
                       f"{type(state).__name__}: {state}")
    fourth = _Instance(follower_driver(sc, robot, law=spec).law, sc.tick_deadline_s)
    if state is not None:
        try:
            fourth.law.restore(state)  # type: ignore[attr-defined]  # _state_of checked it
        except Exception as exc:  # the law's, reported
            return Finding("restores", False, f"tick {half}: restore(state()) raised "
                           f"{type(exc).__name__}: {exc}{_where(exc)}")
    for obs in rest:
        if fourth.faulted:
            break
        fourth.call(obs)
    differ = _first_difference(first.calls[half:], fourth.calls)
    if state is None:
        return Finding("restores", True, "no state()/restore(): " + (
            f"none needed, fed from tick {half} afresh it answers as the first" if differ is
            None else f"fed from tick {half} afresh it answers otherwise (tick "
            f"{differ[0].tick}): it has memory, so a fork of a run of it goes on otherwise "
            "than the run (give it the hooks, docs/laws.md)"))
    if differ is None:
        return Finding("restores", True, f"restored from state() at tick {half}: the first's "
                       f"commands at all {len(fourth.calls)} ticks after")
    x, z = differ
    return Finding("restores", False, f"tick {x.tick}: restored from state() at tick {half} it "
                   f"said {_said(z)} where the first said {_said(x)}: state() misses some of "
                   "what it carries, so a fork of a run of it goes on otherwise")


def _reads_missing(exc: BaseException | None) -> bool:
    """Whether ``exc`` is the AttributeError of a field an observation has not."""
    return isinstance(exc, AttributeError) and isinstance(getattr(exc, "obj", None),
                                                          Observation)


def _errors(calls: list[_Call]) -> list[Finding]:
    """``fields`` and ``raises``: the first call of each kind that raised."""
    missing = next((c for c in calls if _reads_missing(c.error)), None)
    other = next((c for c in calls if c.error is not None and not _reads_missing(c.error)),
                 None)
    if missing is None:
        fields = Finding("fields", True, "it read only fields an observation has")
    else:
        err = missing.error
        assert err is not None
        name = getattr(err, "name", None) or str(err)
        fields = Finding("fields", False, f"tick {missing.tick}: it reads obs.{name}, which "
                         f"an observation has not{_where(err)} (it has: "
                         f"{', '.join(OBSERVATION_FIELDS)})")
    if other is None or other.error is None:
        raises = Finding("raises", True, "no call raised" if missing is None else
                         "no call raised anything but that AttributeError")
    else:
        exc = other.error
        raises = Finding("raises", False, f"tick {other.tick}: {type(exc).__name__}: "
                         f"{' '.join(str(exc).split())[:200]}{_where(exc)}; a run parks its "
                         "robot there")
    return [fields, raises]


def _is_number_pair(out: object) -> bool:
    return isinstance(out, (tuple, list)) and len(out) == 2 and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) for x in out)


def _shape(out: object) -> str:
    if isinstance(out, (tuple, list)):
        inner = ", ".join(f"{type(x).__module__}.{type(x).__name__}"
                          if type(x).__module__ != "builtins" else type(x).__name__
                          for x in out)
        return f"{type(out).__name__}({inner})"
    return type(out).__name__


def _returns(calls: list[_Call]) -> list[Finding]:
    """``returns`` and ``finite``: what the driver would make of each return."""
    returned = [c for c in calls if c.error is None]
    if not returned:
        none = "no call returned"
        return [Finding("returns", None, none), Finding("finite", None, none)]
    wrong = next((c for c in returned if not _is_number_pair(c.out)), None)
    if wrong is not None:
        hint = ""
        if any(type(x).__module__ == "numpy" for x in (
                wrong.out if isinstance(wrong.out, (tuple, list)) else (wrong.out,))):
            hint = (" (of numpy's scalars only float64 is a Python float: return "
                    "float(v), float(omega))")
        returns = Finding("returns", False, f"tick {wrong.tick}: {wrong.refusal}{hint}; a run "
                          "parks its robot there")
    else:
        shapes = sorted({_shape(c.out) for c in returned})
        exact = shapes == ["tuple(float, float)"]
        returns = Finding("returns", True, "a tuple of two floats every time" if exact else
                          f"{', '.join(shapes)}: a run takes it as (float(v), float(omega))")
    bad = next((c for c in returned if _is_number_pair(c.out) and c.refusal), None)
    finite = Finding("finite", True, "every command finite") if bad is None else \
        Finding("finite", False, f"tick {bad.tick}: {bad.refusal}; a run parks its robot there")
    if wrong is not None and bad is None:
        finite = Finding("finite", True, "every command that was two numbers was finite")
    return [returns, finite]


def _first_difference(a: list[_Call], b: list[_Call]) -> tuple[_Call, _Call] | None:
    for x, y in zip(a, b, strict=False):
        if _key(x) != _key(y):
            return x, y
    return None


def _said(call: _Call) -> str:
    if call.error is not None:
        return f"raised {type(call.error).__name__}"
    return _shown(call.out)


def _agree(a: list[_Call], b: list[_Call]) -> Finding:
    differ = _first_difference(a, b)
    if differ is None:
        return Finding("agrees", True, f"two side by side: the same commands at all "
                       f"{min(len(a), len(b))} ticks, bit for bit")
    x, y = differ
    return Finding("agrees", False, f"tick {x.tick}: the first said {_said(x)}, the second "
                   f"{_said(y)}: hidden randomness (an unseeded or shared RNG, the clock) or "
                   "state shared between instances (a global, a class attribute)")


def _fresh_agrees(first: _Instance, third: _Instance) -> Finding:
    differ = _first_difference(first.calls, third.calls)
    if differ is None:
        return Finding("fresh", True, f"a third, built after they ran: the first's commands "
                       f"at all {min(len(first.calls), len(third.calls))} ticks")
    x, z = differ
    return Finding("fresh", False, f"tick {x.tick}: it said {_said(z)} where the first said "
                   f"{_said(x)}: state outlives an instance (a global, a class attribute, a "
                   "cache), so a law's commands depend on what ran before it in its process")


def _cost(calls: list[_Call], dt_s: float, deadline_s: float, fed: int, total: int,
          budget_s: float | None) -> Finding:
    """``cost``: a call over the deadline fails; else the median and the slowest.
    ``budget_s``: the check's budget, if it ran out."""
    if not calls:
        return Finding("cost", None, "no call made")
    slow = next((c for c in calls if c.took_s > deadline_s), None)
    if slow is not None:
        return Finding("cost", False, f"tick {slow.tick}: a call took {slow.took_s:.3g} s, over "
                       f"sim.tick_deadline_s = {deadline_s:g} s; a run parks its robot there")
    slowest = max(calls, key=lambda c: c.took_s)
    median_s = statistics.median(c.took_s for c in calls)
    detail = (f"median {_duration(median_s)}, max {_duration(slowest.took_s)} (tick "
              f"{slowest.tick}) of {len(calls)} calls; a tick is {dt_s * 1e3:g} ms, "
              f"sim.tick_deadline_s {deadline_s:g} s")
    if budget_s is not None:
        detail += f"; fed {fed} of {total} observations: the check's {budget_s:g} s ran out"
    return Finding("cost", True, detail)


def _duration(seconds: float) -> str:
    return f"{seconds * 1e6:.0f} µs" if seconds < 1e-3 else f"{seconds * 1e3:.3g} ms"


def all_pass(findings: Sequence[Finding]) -> bool:
    """Whether no check failed (one that could not be made is no failure)."""
    return all(f.ok is not False for f in findings)
