"""A follower's law behind the framework: the observation in, the command checked.

:class:`LawDriver` builds the :class:`~swarm.model.laws.contract.Observation` of a
tick from the poses the controller sees and calls the law. A law that raises,
returns anything but two finite numbers, or takes longer than the tick deadline
(wall time of the call) is at fault: the driver answers (0, 0) from then on, never
calls the law again, and says why in :attr:`LawDriver.fault` (the controller puts
it in its command, ``law_fault``; world parks the robot on seeing it). So a law
that misbehaves stops its own robot, the same way in-process and distributed, and
nobody else's. (A call that never returns hangs an in-process run; a distributed
run's watchdog parks that robot, ``stalled``.)
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from swarm.model.formation import formation_slot
from swarm.model.kinematics import Pose
from swarm.model.laws.contract import (
    Command,
    Law,
    LawContext,
    Observation,
    ObservationBatch,
    batch_method,
)
from swarm.model.snapshot import Fields, SnapshotError, plain

#: Observation's fields in order, without its __new__'s call (built every tick)
_make = tuple.__new__
#: A fault's reason is cut to this many characters (it travels in every command).
MAX_REASON = 300


def _shown(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def command_refusal(out: object) -> str | None:
    """Why ``out`` is no command (None: it is two finite real numbers)."""
    if not isinstance(out, (tuple, list)) or len(out) != 2:
        return f"returned {_shown(out)}, not (v, omega)"
    for name, value in zip(("v", "omega"), out, strict=True):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"returned {name} = {_shown(value)}, not a number"
        if not math.isfinite(value):
            return f"returned {name} = {value!r}"
    return None


class LawDriver:
    """One follower's law, the observation it gets and the check of what it gives."""

    def __init__(self, law: Law, name: str, context: LawContext, deadline_s: float) -> None:
        self.law = law
        self.name = name
        self.context = context
        self.deadline_s = deadline_s
        self.fault: dict[str, str] | None = None  # {"law": name, "reason": ...} once at fault
        slot = context.slot
        self.reference, self.d, self.phi = slot.reference, slot.d, slot.phi
        self.obstacles = context.obstacle_index

    def snapshot(self) -> dict[str, Any]:
        """Its fault (None: none) and its law's own state, if the law offers one
        (``state()``, docs/laws.md), by the law's name."""
        state = getattr(self.law, "state", None)
        return {"law": self.name, "fault": self.fault,
                "state": plain(state(), "state") if callable(state) else None}

    def restore(self, state: Fields) -> None:
        """Take up :meth:`snapshot`'s state again. The law's own state goes to its
        ``restore(state)`` only if it is a state of the same law (a fork that changes
        the law starts the new one afresh)."""
        fault = state.get("fault")
        if fault is None:
            self.fault = None
        else:
            f = state.sub("fault")
            self.fault = {"law": f.text("law"), "reason": f.text("reason")}
        own = state.get("state")
        restore = getattr(self.law, "restore", None)
        if own is None or state.text("law") != self.name or not callable(restore):
            return
        try:
            restore(plain(own, f"{state.at}.state"))
        except SnapshotError:
            raise
        except Exception as exc:  # the law's fault: its restore refused its own state
            raise SnapshotError(f"{state.at}.state", f"law {self.name}'s restore raised "
                                f"{type(exc).__name__}: {exc}") from None

    def _fail(self, reason: str) -> Command:
        reason = " ".join(reason.split())
        if len(reason) > MAX_REASON:
            reason = reason[:MAX_REASON - 3] + "..."
        self.fault = {"law": self.name, "reason": reason}
        return 0.0, 0.0

    def observe(self, tick: int, t: float, obs_tick: int, poses: Mapping[str, Pose]
                ) -> Observation | None:
        """The observation of tick ``tick`` from the poses of ``obs_tick`` (None: its
        reference is not in the world, yet)."""
        ctx = self.context
        robot = ctx.robot_id
        ref = poses.get(self.reference)
        if ref is None:
            return None
        obs: Observation = _make(Observation, (
            tick, t, ctx.dt_s, obs_tick, robot, poses[robot], self.reference, ref,
            formation_slot(ref, self.d, self.phi), self.d, self.phi, ctx.limits,
            ctx.formation, ctx.sensing_radius_m, poses, self.obstacles))
        return obs

    def act(self, obs: Observation) -> Command:
        """The law's command for ``obs``, checked (at fault: (0, 0), for good)."""
        if self.fault is not None:
            return 0.0, 0.0
        start = time.perf_counter()
        try:
            out = self.law.command(obs)
        except Exception as exc:  # the law's fault, not the run's
            return self._fail(f"raised {type(exc).__name__}: {exc}")
        took = time.perf_counter() - start
        if took > self.deadline_s:
            return self._fail(f"took {took:.3g} s, over the tick deadline "
                              f"(sim.tick_deadline_s = {self.deadline_s:g} s)")
        if type(out) is tuple and len(out) == 2:
            v, w = out
            # the common case, two finite floats, checked without a call
            if type(v) is float and type(w) is float and v - v == 0.0 and w - w == 0.0:
                return out
        refusal = command_refusal(out)
        if refusal is not None:
            return self._fail(refusal)
        return float(out[0]), float(out[1])

    def __call__(self, tick: int, t: float, obs_tick: int, poses: Mapping[str, Pose]
                 ) -> Command:
        """The checked command of tick ``tick`` from the poses of ``obs_tick``: (0, 0)
        while its reference is not in the world (it holds still)."""
        if self.fault is not None:
            return 0.0, 0.0
        obs = self.observe(tick, t, obs_tick, poses)
        return (0.0, 0.0) if obs is None else self.act(obs)


def batch_refusal(out: object, rows: int) -> str | None:
    """Why ``out`` is no batch of ``rows`` commands (None: two float64 arrays of that
    length)."""
    if not isinstance(out, (tuple, list)) or len(out) != 2:
        return f"command_batch returned {_shown(out)}, not (v, omega)"
    for name, value in zip(("v", "omega"), out, strict=True):
        if not isinstance(value, np.ndarray) or value.dtype != np.float64 or \
                value.shape != (rows,):
            what = (f"an array of {value.dtype} and shape {value.shape}"
                    if isinstance(value, np.ndarray) else _shown(value))
            return (f"command_batch returned {name} = {what}, not {rows} float64 values")
    return None


def act_batch(drivers: list[LawDriver], batch: ObservationBatch,
              laws: list[Law] | None = None) -> tuple[np.ndarray, np.ndarray, bool]:
    """Every row's checked command: ``drivers[k]``'s law (all of one class, none at
    fault; ``laws``: theirs, if the caller has the list) for row k, all at once by the
    class's ``command_batch``; and whether any law fell at fault.

    A batch that raises, or returns anything but two float64 arrays of its length,
    puts every law of it at fault; one that takes longer than the tick deadline *per
    row* too (a batch of 10,000 is not judged as one call); a row that is not finite
    puts its own law at fault. A row at fault commands (0, 0)."""
    rows = len(batch)
    method = batch_method(drivers[0].law)
    if method is None:
        raise TypeError(f"{type(drivers[0].law).__name__} offers no command_batch")
    start = time.perf_counter()
    try:
        out = method([d.law for d in drivers] if laws is None else laws, batch)
    except Exception as exc:  # the law's fault, not the run's
        return _fail_all(drivers, f"command_batch raised {type(exc).__name__}: {exc}")
    took = time.perf_counter() - start
    refusal = batch_refusal(out, rows)
    if refusal is not None:
        return _fail_all(drivers, refusal)
    deadline = drivers[0].deadline_s  # the run's (sim.tick_deadline_s), the same for all
    if rows and took / rows > deadline:
        return _fail_all(drivers, f"took {took / rows:.3g} s a robot in command_batch, over "
                                  f"the tick deadline (sim.tick_deadline_s = {deadline:g} s)")
    v, w = out
    finite = np.isfinite(v) & np.isfinite(w)
    if finite.all():
        return v, w, False
    for k in np.flatnonzero(~finite).tolist():
        drivers[k]._fail(command_refusal((float(v[k]), float(w[k]))) or "")
    return np.where(finite, v, 0.0), np.where(finite, w, 0.0), True


def _fail_all(drivers: list[LawDriver], reason: str) -> tuple[np.ndarray, np.ndarray, bool]:
    for d in drivers:
        d._fail(reason)
    return np.zeros(len(drivers)), np.zeros(len(drivers)), True
