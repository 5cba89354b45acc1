"""``result.json``, typed: one definition for the value, the file and its schema.

The models below are the only description of a run's result. The writer builds a
:class:`Result` and :func:`write_result` dumps it; every reader gets one back from
:func:`read_result` (or :func:`parse_result`) and uses attributes from then on.
``docs/result.schema.json`` (JSON Schema, draft 2020-12) is :func:`result_schema`
of these models, written by ``python tools/result_schema.py`` and held equal to it
by ``tests/unit/test_result.py``; ``docs/result.md`` says what each field means.

Why pydantic models rather than TypedDicts and a hand-written schema: pydantic is
already what parses the config, it turns one class into the typed value, the
validation of a file read back and the JSON Schema, so the three cannot drift; a
TypedDict would need the schema written (and kept) a second time.

Absent and null are different things here. A field a kind of run does not have
(``path`` of a distributed run, ``endpoint`` of an in-process one, a robot's
transient metrics when world has none for it) is left out of the file; a field
that is null says "not finite" or "did not happen" (see ``docs/result.md``). So
the file is dumped with ``exclude_unset``: a field the writer did not set, or a
file read back did not have, is not written.

Versions: ``result_version`` is :data:`RESULT_VERSION`. An additive change (a new
field that older files may lack, so it has a default) keeps the number: every
file of that number still parses. A field removed, renamed or given another type
or meaning bumps it. The models refuse keys they do not know (``extra="forbid"``)
except in an event, whose body is the event's own: a writer cannot add a field
without adding it here, hence to the schema and its test.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator
from pydantic.json_schema import SkipJsonSchema

from swarm.files import write_json_atomic

#: The version of the file's layout this code writes and reads (rule: module docstring).
RESULT_VERSION: Literal[1] = 1
#: The JSON Schema dialect of :func:`result_schema`.
SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"

#: (x m, y m, θ rad)
PoseXYT = tuple[float, float, float]


def _drop_default(schema: dict[str, Any]) -> None:
    schema.pop("default", None)


def _absent(description: str) -> Any:
    """A field some kinds of run leave out of the file (absent, never null): None in
    the typed value, not written, and the schema neither requires it nor allows null."""
    return Field(default=None, description=description, json_schema_extra=_drop_default)


#: The type a field that may be absent adds to its own (``float | Absent``).
Absent = SkipJsonSchema[None]


class _Model(BaseModel):
    """A part of the result whose absent-only fields (:func:`_absent`) refuse null."""

    model_config = ConfigDict(frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _absent_is_not_null(cls, data: Any) -> Any:
        if isinstance(data, Mapping):
            for name, info in cls.model_fields.items():
                if info.json_schema_extra is _drop_default and name in data \
                        and data[name] is None:
                    raise ValueError(f"{name}: null (leave it out instead)")
        return data


class _Strict(_Model):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Robot(_Strict):
    """One robot at the end of the run, with the paper's error metrics and (when world
    measured it) how it got there (:mod:`swarm.model.metrics`)."""

    id: str
    role: Literal["leader", "follower"]
    reference: str | Absent = _absent(
        "a follower's reference: the robot its errors are measured against (leader, or the "
        "one ahead of it in a chain); absent for the leader")
    final_pose: PoseXYT = Field(description="x m, y m, θ rad at the last tick")
    distance_error_m: float | None = Field(description=(
        "leader: distance to its goal; follower: |‖p_L − p_i‖ − d_i|, L its reference. "
        "null: not finite "
        "(or a robot without a slot)"))
    angle_error_rad: float | None = Field(description=(
        "leader: wrapped heading error to its goal; follower: wrapped φ error. null: as "
        "distance_error_m"))
    settling_time_s: float | None = Field(default=None, description=(
        "when it entered the settling band for good; null: out of it at the last tick"))
    iae_distance_m_s: float | Absent = _absent("Σ |e_d| dt over the ticks it was in the run")
    iae_angle_rad_s: float | Absent = _absent("Σ |e_a| dt over the ticks it was in the run")
    peak_error_after_settling_m: float | None = Field(default=None, description=(
        "max e_d from its settling tick on; null: it never settled"))
    path_length_m: float | Absent = _absent("Σ ‖p_{k+1} − p_k‖")
    control_effort: float | Absent = _absent(
        "Σ (v² + ω²) dt of the commands world applied (m²/s + rad²/s)")

    @property
    def has_transient(self) -> bool:
        """Whether world measured how this robot got there (the transient metrics)."""
        return self.path_length_m is not None


class Collision(_Strict):
    """A contact that began at ``tick``: two robots, or a robot and ``obstacle``."""

    tick: int
    time_s: float
    a: str
    b: str = Field(description="the other robot, or \"obstacle\"")


class Event(_Model):
    """Something that happened during the run: world's events (``start``, ``join``,
    ``leave``, ``collision``, ...) and the launcher's own (``process_exit``,
    ``restart``). The body is the event's own and stays loosely typed: every key of it
    besides ``kind``, ``t`` and ``tick`` is kept as it came."""

    model_config = ConfigDict(extra="allow", frozen=True)

    kind: str
    t: float = Field(description="simulated s (the launcher's own: the newest it had seen)")
    tick: int | Absent = _absent("the tick (absent from the launcher's own events)")


class SettlingBand(_Strict):
    """The band a robot must stay in to count as settled."""

    m: float | None = Field(description="m; null: world reported no metrics")
    rad: float | None = Field(description="rad; null: world reported no metrics")


class Paper(_Strict):
    """What the paper reports for this experiment (the config's ``[paper]``)."""

    duration_s: float | None
    final_leader: PoseXYT | None
    final_followers: list[PoseXYT]


class Parent(_Strict):
    """The run a fork started from (``swarm up --from FILE --at T``)."""

    run_id: str = Field(description="the parent's run id")
    file: str = Field(description="the parent's log, as given to --from")
    tick: int = Field(description="the tick of the snapshot the fork started from (its "
                                  "log's first)")


class Result(_Strict):
    """``result.json``: a run's outcome (``docs/result.md``)."""

    result_version: Literal[1] = Field(description=(
        "the layout's version: additive changes keep it, a field removed, renamed or "
        "retyped bumps it"))
    config: str = Field(description="the config file as given")
    name: str
    preset: Literal["swarm", "paper"]
    mode: Literal["distributed", "in-process"]
    seed: int
    dt: float = Field(description="s, one tick")
    completed: bool = Field(description="every robot converged, nothing parked")
    reason: str
    parked: list[str] = Field(description="robots held still because their process went")
    parked_joiners: list[str] = Field(default_factory=list, description=(
        "robots a spawn request added whose joiner never announced itself, or that stalled "
        "3 times (JOINER_STALLS): parked too, "
        "but not of the configured swarm, so they fail no run"))
    sim_time_s: float
    wall_time_s: float
    ticks: int
    collisions: list[Collision]
    min_separation_m: float | None = Field(description=(
        "smallest centre-to-centre distance of two robots; null: never two robots"))
    min_obstacle_clearance_m: float | None = Field(description=(
        "smallest gap from a robot's edge to an obstacle cell, negative in contact; "
        "null: no obstacle"))
    robots: list[Robot]
    events: list[Event]
    run_id: str
    time_to_formation_s: float | None = Field(description=(
        "the latest settling time; null: some robot never settled"))
    settling_band: SettlingBand
    paper: Paper | Absent = _absent("absent when the config has no [paper]")
    path: list[tuple[float, float]] | Absent = _absent(
        "in-process only: the planner's A* waypoints (m)")
    endpoint: str | Absent = _absent("distributed only: the router's endpoint")
    rate: float | Literal["max"] | Absent = _absent(
        "distributed only: the real-time factor asked for")
    rejected: dict[str, dict[str, int]] | Absent = _absent(
        "distributed only: payloads each process refused, by key")
    rejected_total: int | Absent = _absent("distributed only: the sum of rejected")
    unknown_reporters: list[str] | Absent = _absent(
        "distributed only: nodes that reported on rejected/* but are no process of the "
        "run (their numbers are not in rejected), each named once")
    mcap: str | None = Field(description="the log's file name; null: not recorded")
    mcap_complete: bool | None = Field(default=None, description=(
        "distributed only: false when the recorder died before the end, lost its session "
        "during the run (world's leave of recorder/recorder: ticks are missing) or was "
        "stopped still logging (a process_exit, leave or recorder_stopped event); null: "
        "not recorded"))
    real_time_factor: float | Absent = _absent(
        "distributed only: simulated s / wall s, start-up and shutdown included")
    startup_s: float | Absent = _absent(
        "distributed only: wall s from starting the processes to the first clock the "
        "launcher saw")
    lockstep_ticks_per_s: float | Absent = _absent(
        "distributed only: ticks / wall s from that first clock to done")
    metrics: dict[str, float | None] | Absent = _absent(
        "the config's own metrics ([metrics] plugins), by name; null: not measured "
        "(the plug-in gave NaN). Absent when the config names none")
    metric_errors: dict[str, str] | Absent = _absent(
        "a metric plug-in that failed: its name -> what went wrong (its values are "
        "missing from metrics). Absent when the config names none")
    counts: dict[str, int] | Absent = _absent(
        "how many messages world put on each key of the log (event/done's counts: "
        "clock, poses, cmd/<robot> taken in, event/<kind>, state/world), what swarm log "
        "verify checks the log against; a fork's include its parent's before the fork")
    parent: Parent | Absent = _absent(
        "a fork only (swarm up --from): the run it started from and the tick")
    changes: list[str] | Absent = _absent(
        "a fork only: the changes it made to its parent's config, as given (--law, "
        "--set, ...); empty: none, the parent's run from the tick on")

    @property
    def succeeded(self) -> bool:
        """Converged (every robot on target), no collision, no robot parked."""
        return self.completed and not self.collisions and not self.parked

    @property
    def followers(self) -> list[Robot]:
        """The followers, in the file's order."""
        return [r for r in self.robots if r.role == "follower"]

    def to_json_dict(self) -> dict[str, Any]:
        """What the file holds (JSON types): every field set, none of those left unset."""
        return self.model_dump(mode="json", exclude_unset=True)


def parse_result(data: Mapping[str, Any]) -> Result:
    """``data`` (a decoded ``result.json``) as a :class:`Result`; raises pydantic's
    ``ValidationError`` (a ``ValueError``) if it is not one of this version."""
    return Result.model_validate(data)


def read_result(path: Path) -> Result:
    """The ``result.json`` at ``path``; ``OSError`` if unreadable, ``ValueError`` if it is
    not JSON or not a result of this version."""
    return parse_result(json.loads(path.read_text(encoding="utf-8")))


def write_result(path: Path, result: Result) -> None:
    """Write ``result`` to ``path`` atomically."""
    write_json_atomic(path, result.to_json_dict())


def result_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of ``result.json``."""
    return {"$schema": SCHEMA_DIALECT, **Result.model_json_schema()}


def result_schema_text() -> str:
    """:func:`result_schema` as ``docs/result.schema.json`` holds it."""
    return json.dumps(result_schema(), indent=2, ensure_ascii=False) + "\n"
