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

from swarm.model.formation import formation_slot
from swarm.model.kinematics import Pose
from swarm.model.laws.contract import Command, Law, LawContext, Observation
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
