"""Typed, validated bus messages: one decoder per key kind; nothing past it is trusted.

Each ``decode_*`` takes the raw payload bytes and returns a frozen dataclass or
raises :class:`Rejected`, whose one-line text names the key kind, the field
and the reason (``cmd/f1: v_lin: not a finite number``). The encoders stay in
:mod:`swarm.bus.codec` (their bytes are pinned by the behaviour fixture);
``docs/protocol.md`` is the wire contract these decoders enforce.

Every decoder checks, in this order: the payload size
(:data:`MAX_PAYLOAD_BYTES`); msgpack that decodes completely, with ``str`` or
``bytes`` map keys only (``strict_map_key``; a ``bytes`` key is refused
next) and no extension type (the ``ext_hook`` refuses them; msgpack turns
ext −1 into a ``Timestamp`` without asking the hook, so the type checks
refuse those); a top-level map with ``_v == SCHEMA_VERSION``; then each
field's exact type (``bool`` is not an ``int``; an ``int`` is taken where a
number is expected, because msgpack may carry ``0`` as one), finite floats,
ticks in ``0..MAX_TICK`` (and in the caller's ``tick_window``), robot ids
matching :data:`ID_PATTERN`, container arity and the robot cap.

**Unknown fields are ignored** (forward compatibility: a newer sender may add
one without a schema bump), but they must still be *plain* values: nil,
bool, int, finite float, str, or arrays and string-keyed maps of those,
nested at most :data:`MAX_DEPTH` deep (no bin: only the clock's ``xyt`` is bin). Event
bodies obey the same rule; it is what :data:`Plain` means.

Arrays decode as tuples (``use_list=False``) and the results' containers are
typed read-only (``Mapping``, ``tuple``); the mappings are fresh dicts owned
by the caller. The clock decoder runs once per tick in every controller with
every robot's pose, so the poses come packed (one bin of float64, unpacked
by one ``struct`` call and checked finite by one sum) and the ids are one set
lookup when seen before; the precise, slower checks run only to say why a
payload is refused (``tools/bench/bench_messages.py`` measures it).
"""

from __future__ import annotations

import math
import re
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, NoReturn, TypeAlias

import msgpack

from swarm.bus.layouts import command_fields
from swarm.model.posetable import BYTES_PER_POSE, PoseTable
from swarm.model.scenario import MAX_ROBOTS as SCENARIO_MAX_ROBOTS
from swarm.model.scenario import ROBOT_ID_PATTERN

#: The ``_v`` these decoders accept. It is codec.SCHEMA_VERSION (a test pins the
#: two together); not imported from there so that ``mypy --strict`` of this
#: module does not depend on the codec module's typing.
SCHEMA_VERSION = 1

#: Largest payload a decoder looks at (bytes). It bounds what one message can
#: make a receiver allocate before any field is checked (msgpack may turn each
#: byte into an object). The design point is ~1000 robots: a clock is ≈33 kB
#: there, a snapshot with its config text ≈160 kB, so 1 MiB leaves ≥ 6×
#: headroom while a flood of maximal messages stays cheap to refuse.
MAX_PAYLOAD_BYTES = 1 << 20
#: Most robots a clock, snapshot or done event may list (the model's
#: :data:`~swarm.model.scenario.MAX_ROBOTS`, which a config and a join are held to:
#: 10× the design point). It bounds the per-tick work a controller can be made to do
#: (its laws are O(N) in the robots it sees). A clock's pose costs 24 bytes plus its
#: id (≥ 2), so no clock of more than ≈40,000 robots fits in MAX_PAYLOAD_BYTES; the
#: maps of done and the snapshot, with poses of small ints, would let ≈170,000 in.
MAX_ROBOTS = SCENARIO_MAX_ROBOTS
#: Deepest nesting of plain values, the payload map counting as level 1. Far
#: more than any message needs (done's collisions are 3); it keeps code that
#: walks a body recursively (JSON dumps, the TUI) away from Python's limit.
MAX_DEPTH = 8
#: Largest tick (2**53: beyond it a tick no longer maps to a distinct float t).
MAX_TICK = 2**53
#: Robot ids (and event kinds, liveliness roles): the config's own pattern.
ID_PATTERN = ROBOT_ID_PATTERN
#: A run id becomes a key-expression chunk: no ``/ * $ ? #``, no control chars.
RUN_PATTERN = r"^[^/*$?#\x00-\x1f\x7f]{1,256}$"

_ID = re.compile(ID_PATTERN[1:-1])  # used with fullmatch: "$" would let a final "\n" in
_RUN = re.compile(RUN_PATTERN[1:-1])


#: :data:`RUN_PATTERN` for a person.
RUN_ID_RULE = "1-256 characters, none of / * $ ? # and no control character"


def is_run_id(text: str) -> bool:
    """Whether ``text`` can be a run id (:data:`RUN_PATTERN`, :data:`RUN_ID_RULE`)."""
    return _RUN.fullmatch(text) is not None


def is_robot_id(text: str) -> bool:
    """Whether ``text`` is a robot id (:data:`ID_PATTERN`)."""
    return _ID.fullmatch(text) is not None


def run_flag_refusal(text: str) -> str | None:
    """Why ``--run TEXT`` names no run id, in one line (None: it can be one)."""
    return None if is_run_id(text) else f"--run: {text!r} is no run id ({RUN_ID_RULE})"


_MISSING: Any = object()
#: Ids that matched ID_PATTERN before (only speed depends on it, never a result).
_KNOWN_IDS: set[str] = set()
_KNOWN_IDS_MAX = 4 * MAX_ROBOTS

Pose: TypeAlias = tuple[float, float, float]
Plain: TypeAlias = "bool | int | float | str | tuple[Plain, ...] | dict[str, Plain] | None"


class Rejected(ValueError):
    """A payload refused: ``key``, ``field`` and ``reason``, always one line."""

    def __init__(self, key: str, field: str, reason: str) -> None:
        self.key, self.field, self.reason = _one_line(key), _one_line(field), _one_line(reason)
        super().__init__(f"{self.key}: {self.field}: {self.reason}")

    def __reduce__(self) -> tuple[type[Rejected], tuple[str, str, str]]:
        return type(self), (self.key, self.field, self.reason)


def _one_line(text: str, limit: int = 200) -> str:
    if not text.isprintable():
        text = text.encode("unicode_escape").decode("ascii")
    return text if len(text) <= limit else text[:limit - 1] + "…"


def _show(value: object) -> str:
    """A short, safe rendering of a value for a reason."""
    return _one_line(repr(value), 40)


_KIND_NAMES = {type(None): "nil", bool: "bool", int: "integer", float: "float", str: "string",
               bytes: "bin", tuple: "array", dict: "map", msgpack.Timestamp: "Timestamp (ext -1)"}


def _kind_of(value: object) -> str:
    """The msgpack name of a decoded value's type."""
    return _KIND_NAMES.get(type(value), type(value).__name__)


# -- results ---------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class LinkRx:
    """What the simulated network did to a message: lost, or delayed ``delay`` s."""

    dropped: bool
    delay: float


@dataclass(frozen=True, slots=True)
class LawFault:
    """A follower's law is at fault (docs/laws.md): its name and why, one line each."""

    law: str
    reason: str


@dataclass(frozen=True, slots=True)
class ClockMsg:
    """``clock``: tick k, t_k (s) and every robot's pose (m, m, rad) of tick k."""

    tick: int
    t: float
    poses: PoseTable


@dataclass(frozen=True, slots=True)
class PoseMsg:
    """``pose/<robot>``: one robot's pose of tick k (x, y in m, theta in rad).

    ``cmd_tick``: the tick of the command that moved it (−1: none yet; None:
    not said); ``cmd_rx``: what the network did to that command; ``stale``:
    the command was too old and the robot was stopped; ``parked``: its
    controller is gone.
    """

    tick: int
    t: float
    x: float
    y: float
    theta: float
    cmd_tick: int | None = None
    cmd_rx: LinkRx | None = None
    stale: bool = False
    parked: bool = False


@dataclass(frozen=True, slots=True)
class PosesMsg:
    """``poses``: every robot's pose of tick k with its notes (one message a tick);
    ``bodies``: each robot's entry as it came (its ``pose/<robot>`` body); ``cmds``:
    the commands world took in since its last relay, when they ride here."""

    tick: int
    t: float
    robots: Mapping[str, PoseMsg]
    bodies: Mapping[str, Mapping[str, Any]]
    #: the commands world relays in this ``poses`` (as a ``cmds`` message carries them;
    #: each checked by its reader as the ``cmd/<robot>`` payload it is), if any
    cmds: tuple[tuple[str, bytes], ...] = ()


@dataclass(frozen=True, slots=True)
class CmdMsg:
    """``cmd/<robot>``: (v_lin m/s, omega rad/s) computed for tick k.

    ``obs_tick``: the tick of the poses it was computed from (−1: none had
    arrived; None: not said); ``rx``: what the network did to those poses;
    ``law_fault``: the follower's law is at fault (its robot is to be parked).
    """

    tick: int
    t: float
    v_lin: float
    omega: float
    obs_tick: int | None = None
    rx: LinkRx | None = None
    law_fault: LawFault | None = None


_new = object.__new__
_cmd_slots = tuple(getattr(CmdMsg, name).__set__ for name in
                   ("tick", "t", "v_lin", "omega", "obs_tick", "rx", "law_fault"))


def _cmd_of(tick: int, t: float, v_lin: float, omega: float, obs_tick: int,
            rx: LinkRx | None) -> CmdMsg:
    """``CmdMsg(tick, t, v_lin, omega, obs_tick, rx)``, its slots set directly: the same
    value for half what its frozen ``__init__`` costs (an ``object.__setattr__`` call a
    field), which world and the recorder paid a command each (the fast path's)."""
    cmd = _new(CmdMsg)
    s_tick, s_t, s_v, s_omega, s_obs, s_rx, s_fault = _cmd_slots
    s_tick(cmd, tick)
    s_t(cmd, t)
    s_v(cmd, v_lin)
    s_omega(cmd, omega)
    s_obs(cmd, obs_tick)
    s_rx(cmd, rx)
    s_fault(cmd, None)
    return cmd


@dataclass(frozen=True, slots=True)
class CmdsMsg:
    """``cmds``: the commands world took in since its last ``cmds``, each as
    (robot, the ``cmd/<robot>`` payload as it came), in the order they came (tick
    ``tick``, sim time ``t`` s: when world put them on); ``last``: world's last
    ``cmds`` of the run (after its drain: nothing of world's comes after it)."""

    tick: int
    t: float
    cmds: tuple[tuple[str, bytes], ...]
    last: bool = False


@dataclass(frozen=True, slots=True)
class StatePart:
    """``state/<owner>``: part ``part`` of ``parts`` of a snapshot of ``owner``'s state
    (``world``, or a controller's robot) at tick ``tick`` (sim time ``t`` s): ``data``,
    a piece of the snapshot's msgpack bytes (:func:`join_state` puts them together)."""

    owner: str
    tick: int
    t: float
    part: int
    parts: int
    data: bytes


@dataclass(frozen=True, slots=True)
class StateMsg:
    """A snapshot put together from its parts: ``owner``'s state at ``tick`` (sim time
    ``t`` s), a plain map (``state``) that the model's ``restore`` checks field by field
    (:mod:`swarm.model.snapshot`)."""

    owner: str
    tick: int
    t: float
    state: Mapping[str, Any]


@dataclass(frozen=True, slots=True)
class PathMsg:
    """``path/<robot>`` and the ``plan`` reply: waypoints (m) for ``robot``."""

    t: float
    robot: str
    points: tuple[tuple[float, float], ...]


@dataclass(frozen=True, slots=True)
class Event:
    """``event/<kind>``: what happened at tick k, t (s); ``body`` is every other field."""

    kind: str
    t: float
    tick: int
    body: Mapping[str, Plain]


@dataclass(frozen=True, slots=True)
class Collision:
    """A new contact at ``tick``/``time_s`` (s) between ``a`` and ``b`` (``"obstacle"``)."""

    tick: int
    time_s: float
    a: str
    b: str


@dataclass(frozen=True, slots=True)
class DoneEvent:
    """``event/done``: the outcome of the run (the launcher's result.json comes from it).

    ``slots``: robot -> (d m, phi rad). ``min_separation_m`` is +inf when there
    was never a pair of robots, ``min_obstacle_clearance_m`` +inf when the map
    has no obstacle (negative: a contact). ``lockstep_wall_s``: wall time of
    the lockstep, sent by the world node only.
    """

    t: float
    tick: int
    completed: bool
    reason: str
    ticks: int
    sim_time_s: float
    poses: Mapping[str, Pose]
    slots: Mapping[str, tuple[float, float]]
    parked: tuple[str, ...]
    collisions: tuple[Collision, ...]
    min_separation_m: float
    min_obstacle_clearance_m: float
    lockstep_wall_s: float | None = None
    #: robots a spawn request added whose joiner never announced itself (or that stalled
    #: JOINER_STALLS times): parked, not
    #: of the configured swarm (they fail no run; absent from the payload when none)
    parked_joiners: tuple[str, ...] = ()
    #: how many messages world put on each key of the log, ``done`` included (None:
    #: a world of a release before the counts)
    counts: Mapping[str, int] | None = None


@dataclass(frozen=True, slots=True)
class Snapshot:
    """The ``snapshot`` reply: what a late joiner needs.

    ``config``: the effective config as TOML text (parse it with the config
    schema); ``live``: the liveliness tokens present, as ``role/robot``.
    """

    t: float
    tick: int
    run: str
    config: str
    poses: Mapping[str, Pose]
    slots: Mapping[str, tuple[float, float]]
    parked: tuple[str, ...]
    live: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class SpawnRequest:
    """The ``spawn/<id>`` query: add robot ``id`` (the key's) at ``start`` (m, m, rad),
    slot (d m, phi rad); ``session``: the asking session's zenoh id as it says it, or
    "" (a plain run's one-robot-per-session rule, docs/security.md)."""

    id: str
    start: Pose
    d: float
    phi: float
    session: str = ""
    #: the handed-out mark the asking join made (``swarm.bus.security.hand_out``, as
    #: text), "" if it says none: a world that checks marks refuses a request whose mark
    #: is no longer the identity's
    mark: str = ""


@dataclass(frozen=True, slots=True)
class SpawnReply:
    """The ``spawn`` reply: ``ok`` with ``rejoin`` and the first ``tick``, or a ``reason``."""

    ok: bool
    rejoin: bool = False
    tick: int | None = None
    reason: str = ""


# -- the envelope ----------------------------------------------------------------
class _ExtFound(Exception):
    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


def _no_ext(code: int, _data: bytes) -> NoReturn:
    raise _ExtFound(code)


def _unpack_any(data: bytes, key: str) -> Any:
    """msgpack ``data`` as the bus takes it (string map keys, tuples, no ext types); a
    :class:`Rejected` on ``key``'s payload otherwise."""
    try:
        return msgpack.unpackb(data, raw=False, strict_map_key=True, use_list=False,
                               ext_hook=_no_ext)
    except _ExtFound as exc:
        raise Rejected(key, "payload", f"ExtType {exc.code} is not allowed") from None
    except (ValueError, TypeError) as exc:
        raise Rejected(key, "payload", _unpack_failure(exc)) from None


def _unpack(data: bytes, key: str, limit: int = MAX_PAYLOAD_BYTES) -> dict[str, Any]:
    """The payload's top-level map, of this schema version (at most ``limit`` bytes)."""
    if len(data) > limit:
        raise Rejected(key, "payload", f"{len(data)} bytes, over the {limit}-byte limit")
    msg = _unpack_any(data, key)
    if type(msg) is not dict:
        raise Rejected(key, "payload", f"not a map but {_kind_of(msg)}")
    version = msg.get("_v", _MISSING)
    if version is _MISSING:
        raise Rejected(key, "_v", "missing (no schema version)")
    if type(version) is not int or version != SCHEMA_VERSION:
        raise Rejected(key, "_v", f"schema {_show(version)}, expected {SCHEMA_VERSION}")
    return msg


_PY_TYPE_NAMES = {"NoneType": "nil", "int": "integer", "tuple": "array", "dict": "map"}


def _unpack_failure(exc: Exception) -> str:
    text = str(exc)
    if text.endswith(" is not allowed for map key when strict_map_key=True"):
        name = text.split(" ", 1)[0]
        name = _PY_TYPE_NAMES.get(name, name)
        return f"a map key is {'an' if name[0] in 'aeiou' else 'a'} {name}, not a string"
    return f"not msgpack: {text or type(exc).__name__}"


def _extras(m: Mapping[Any, Any], known: frozenset[str], key: str, depth: int = 1) -> None:
    """Unknown fields are ignored, but must be plain (see the module docstring)."""
    for name, value in m.items():
        if type(name) is not str:
            raise Rejected(key, "payload", f"map key {_show(name)} is not a string")
        if name not in known:
            _plain(value, key, name, depth + 1)


def _plain(value: Any, key: str, field: str, depth: int) -> None:
    kind = type(value)
    if value is None or kind is str or kind is int or kind is bool:
        return
    if kind is float:
        if not math.isfinite(value):
            raise Rejected(key, field, "not a finite number")
        return
    if kind is not tuple and kind is not dict:
        raise Rejected(key, field, f"{_kind_of(value)} is not a plain msgpack value")
    if depth > MAX_DEPTH:
        raise Rejected(key, field, f"nested deeper than {MAX_DEPTH} levels")
    if kind is tuple:
        for i, item in enumerate(value):
            _plain(item, key, f"{field}[{i}]", depth + 1)
        return
    for name, item in value.items():
        if type(name) is not str:
            raise Rejected(key, field, f"map key {_show(name)} is not a string")
        _plain(item, key, f"{field}.{name}", depth + 1)


# -- fields ----------------------------------------------------------------------
def _get(m: Mapping[str, Any], key: str, field: str, within: str = "") -> Any:
    """Field ``field`` of ``m``, which is itself at ``within`` (e.g. ``rx.``) of the payload."""
    value = m.get(field, _MISSING)
    if value is _MISSING:
        raise Rejected(key, within + field, "missing")
    return value


def _int(value: Any, key: str, field: str, lo: int, hi: int) -> int:
    if type(value) is not int:
        raise Rejected(key, field, f"expected an integer, got {_kind_of(value)}")
    if not lo <= value <= hi:
        raise Rejected(key, field, f"{value} is outside {lo}..{hi}")
    return value


def _tick(value: Any, key: str, field: str, window: tuple[int, int] | None) -> int:
    tick = _int(value, key, field, 0, MAX_TICK)
    if window is not None and not window[0] <= tick <= window[1]:
        raise Rejected(key, field, f"{tick} is outside the window {window[0]}..{window[1]}")
    return tick


def _num(value: Any, key: str, field: str) -> float:
    """A finite number (an int is taken, a bool is not) as a float."""
    kind = type(value)
    if kind is float:
        if value - value == 0.0:  # False for inf and NaN
            return value  # type: ignore[no-any-return]  # type(value) is float: mypy narrows isinstance only
        raise Rejected(key, field, "not a finite number")
    if kind is int:
        return float(value)
    raise Rejected(key, field, f"expected a number, got {_kind_of(value)}")


def _time(value: Any, key: str, field: str) -> float:
    t = _num(value, key, field)
    if t < 0.0:
        raise Rejected(key, field, f"{t!r} s is negative")
    return t


def _positive(value: Any, key: str, field: str) -> float:
    x = _num(value, key, field)
    if not x > 0.0:
        raise Rejected(key, field, f"must be > 0 (got {x!r})")
    return x


def _bool(value: Any, key: str, field: str) -> bool:
    if type(value) is not bool:
        raise Rejected(key, field, f"expected true or false, got {_kind_of(value)}")
    return value


def _str(value: Any, key: str, field: str) -> str:
    if type(value) is not str:
        raise Rejected(key, field, f"expected a string, got {_kind_of(value)}")
    return value


def _robot(value: Any, key: str, field: str) -> str:
    if type(value) is not str:
        raise Rejected(key, field, f"expected a robot id, got {_kind_of(value)}")
    if value not in _KNOWN_IDS:
        if _ID.fullmatch(value) is None:
            raise Rejected(key, field, f"not a robot id: {_show(value)} (want {ID_PATTERN})")
        if len(_KNOWN_IDS) >= _KNOWN_IDS_MAX:
            _KNOWN_IDS.clear()  # a flood of new ids costs speed, never memory
        _KNOWN_IDS.add(value)
    return value


def _pair(value: Any, key: str, field: str) -> tuple[float, float]:
    if type(value) is not tuple or len(value) != 2:
        raise Rejected(key, field, f"expected [a, b], got {_arity(value)}")
    return _num(value[0], key, f"{field}[0]"), _num(value[1], key, f"{field}[1]")


def _pose(value: Any, key: str, field: str) -> Pose:
    if type(value) is not tuple or len(value) != 3:
        raise Rejected(key, field, f"expected [x, y, theta], got {_arity(value)}")
    return (_num(value[0], key, f"{field}[0]"), _num(value[1], key, f"{field}[1]"),
            _num(value[2], key, f"{field}[2]"))


def _arity(value: Any) -> str:
    if type(value) is tuple:
        return f"{len(value)} element" + ("" if len(value) == 1 else "s")
    return _kind_of(value)


def _ids(value: Any, key: str, field: str) -> tuple[str, ...]:
    if type(value) is not tuple:
        raise Rejected(key, field, f"expected an array of robot ids, got {_kind_of(value)}")
    if len(value) > MAX_ROBOTS:
        raise Rejected(key, field, f"{len(value)} robots, over the cap of {MAX_ROBOTS}")
    return tuple(_robot(r, key, f"{field}[{i}]") for i, r in enumerate(value))


def _robot_map(value: Any, key: str, field: str) -> dict[str, Any]:
    if type(value) is not dict:
        raise Rejected(key, field, f"expected a map of robot id to value, got {_kind_of(value)}")
    if len(value) > MAX_ROBOTS:
        raise Rejected(key, field, f"{len(value)} robots, over the cap of {MAX_ROBOTS}")
    return value


def _poses(value: Any, key: str, field: str) -> dict[str, Pose]:
    """robot -> [x, y, theta] (done's and the snapshot's poses).

    The fast path only looks: msgpack made every array a tuple, so a pose
    that unpacks into three floats already is the tuple to return, and the
    map is returned as it came. Their sum is finite unless one is not (or it
    overflows: then the slow path decides). Ids seen valid before are in
    :data:`_KNOWN_IDS`, a set lookup instead of a regex match.
    """
    raw = _robot_map(value, key, field)
    known, total = _KNOWN_IDS, 0.0
    try:
        for r, (x, y, th) in raw.items():
            if (r not in known or type(x) is not float or type(y) is not float
                    or type(th) is not float):
                break
            total += x + y + th
        else:
            if total - total == 0.0:
                return raw
    except (TypeError, ValueError):  # not a 3-element sequence
        pass
    poses: dict[str, Pose] = {}
    for r, p in raw.items():
        _robot(r, key, field)
        poses[r] = _pose(p, key, f"{field}.{r}")
    return poses


def _slots(value: Any, key: str, field: str) -> dict[str, tuple[float, float]]:
    slots: dict[str, tuple[float, float]] = {}
    for r, s in _robot_map(value, key, field).items():
        _robot(r, key, field)
        d, phi = _pair(s, key, f"{field}.{r}")
        if not d > 0.0:
            raise Rejected(key, f"{field}.{r}[0]", f"slot distance must be > 0 (got {d!r})")
        slots[r] = (d, phi)
    return slots


def _rx(value: Any, key: str, field: str) -> LinkRx:
    if type(value) is not dict:
        raise Rejected(key, field, f"expected a map, got {_kind_of(value)}")
    dropped = _bool(_get(value, key, "dropped", f"{field}."), key, f"{field}.dropped")
    delay = _num(_get(value, key, "delay", f"{field}."), key, f"{field}.delay")
    if delay < 0.0:
        raise Rejected(key, f"{field}.delay", f"{delay!r} s is negative")
    if len(value) != 2:
        _extras(value, _RX_FIELDS, key, depth=2)
    return LinkRx(dropped, delay)


def _prior_tick(value: Any, key: str, field: str, tick: int) -> int:
    """A tick that came before (or is) ``tick``, −1 for none."""
    return _int(value, key, field, -1, tick)


_RX_FIELDS = frozenset({"dropped", "delay"})


# -- the decoders ----------------------------------------------------------------
_CLOCK_FIELDS = frozenset({"_v", "tick", "t", "ids", "xyt"})


def decode_clock(data: bytes, tick_window: tuple[int, int] | None = None) -> ClockMsg:
    """``clock``; ``tick_window=(lo, hi)`` refuses a tick outside lo..hi (inclusive).

    Its poses come as ``ids`` (distinct robot ids) and ``xyt`` (24 bytes of
    little-endian float64 x, y, θ per id, all finite) and are returned as a
    :class:`~swarm.model.posetable.PoseTable` over those bytes.
    """
    global _last_clock_ids
    m = _unpack(data, "clock")
    tick = _tick(_get(m, "clock", "tick"), "clock", "tick", tick_window)
    t = _time(_get(m, "clock", "t"), "clock", "t")
    raw_ids = _get(m, "clock", "ids")
    known_ids, index = _last_clock_ids
    if raw_ids == known_ids and type(raw_ids) is tuple:  # the ids of the last clock
        ids = known_ids
    else:
        ids = _clock_ids(raw_ids)
        index = dict(zip(ids, range(len(ids)), strict=True))
        if len(index) != len(ids):
            twice = next(r for i, r in enumerate(ids) if index[r] != i)
            raise Rejected("clock", "ids", f"{twice} is listed twice")
        _last_clock_ids = (ids, index)
    xyt = _get(m, "clock", "xyt")
    if type(xyt) is not bytes:
        raise Rejected("clock", "xyt", f"expected bin, got {_kind_of(xyt)}")
    if len(xyt) != BYTES_PER_POSE * len(ids):
        raise Rejected("clock", "xyt", f"{len(xyt)} bytes, expected "
                       f"{BYTES_PER_POSE * len(ids)} ({BYTES_PER_POSE} per robot of ids)")
    poses = PoseTable.from_bytes(ids, xyt, index)
    bad = poses.first_non_finite()
    if bad is not None:
        raise Rejected("clock", f"xyt.{ids[bad[0]]}[{bad[1]}]", "not a finite number")
    if len(m) != 5:
        _extras(m, _CLOCK_FIELDS, "clock")
    return ClockMsg(tick, t, poses)


#: The ids of the last clock that passed, and their index (id -> position): a clock
#: holds the same ids tick after tick, and a tuple compare costs a fifth of checking
#: them and building the index again (at 129 robots). One value, swapped whole.
_last_clock_ids: tuple[tuple[str, ...], dict[str, int]] = ((), {})


def _clock_ids(value: Any) -> tuple[str, ...]:
    """The clock's ``ids``: ids seen valid before are one set lookup (the hot loop)."""
    try:
        if (type(value) is tuple and len(value) <= MAX_ROBOTS
                and _KNOWN_IDS.issuperset(value)):
            return value
    except TypeError:  # an unhashable element: the precise checks say what it is
        pass
    return _ids(value, "clock", "ids")


_POSE_FIELDS = frozenset({"_v", "tick", "t", "x", "y", "theta", "cmd_tick", "cmd_rx", "stale",
                          "parked"})


def decode_pose(data: bytes, robot: str, tick_window: tuple[int, int] | None = None
                ) -> PoseMsg:
    """``pose/<robot>`` (``robot``: the key's last chunk): a channel of the log."""
    key = _key("pose", robot)
    m = _unpack(data, key)
    tick = _tick(_get(m, key, "tick"), key, "tick", tick_window)
    t = _time(_get(m, key, "t"), key, "t")
    return _pose_body(m, key, "", tick, t)


def _pose_body(m: Mapping[Any, Any], key: str, prefix: str, tick: int, t: float,
               depth: int = 1) -> PoseMsg:
    """A pose's own fields (x, y, theta and the notes) from map ``m``, of tick ``tick``."""
    x, y, theta = (_num(_get(m, key, f, prefix), key, prefix + f) for f in ("x", "y", "theta"))
    cmd_tick = m.get("cmd_tick", _MISSING)
    cmd_rx = m.get("cmd_rx", _MISSING)
    msg = PoseMsg(tick, t, x, y, theta,
                  None if cmd_tick is _MISSING else
                  _prior_tick(cmd_tick, key, prefix + "cmd_tick", tick),
                  None if cmd_rx is _MISSING else _rx(cmd_rx, key, prefix + "cmd_rx"),
                  _bool(m.get("stale", False), key, prefix + "stale"),
                  _bool(m.get("parked", False), key, prefix + "parked"))
    _extras(m, _POSE_FIELDS, key, depth)
    return msg


_POSES_FIELDS = frozenset({"_v", "tick", "t", "robots", "cmds"})
#: The fields of a message that an entry of ``poses`` may not carry: the recorder
#: writes an entry as ``{_v, tick, t, **entry}``, so they would overwrite them.
_MESSAGE_FIELDS = frozenset({"_v", "tick", "t"})


def decode_poses(data: bytes, tick_window: tuple[int, int] | None = None) -> PosesMsg:
    """``poses``: every robot's ``pose/<robot>`` body of one tick, in one message.

    ``robots`` maps each id to what its ``pose/<robot>`` message holds but ``_v``,
    ``tick`` and ``t`` (x, y, theta and the notes), checked field by field as
    :func:`decode_pose` checks them (an entry holding ``_v``, ``tick`` or ``t`` is
    refused: written back, it would overwrite the message's); ``bodies`` keeps each
    entry's map as it came, so the recorder writes the very bytes world's per-robot
    message had.
    """
    m = _unpack(data, "poses")
    tick = _tick(_get(m, "poses", "tick"), "poses", "tick", tick_window)
    t = _time(_get(m, "poses", "t"), "poses", "t")
    bodies = _robot_map(_get(m, "poses", "robots"), "poses", "robots")
    robots = _plain_entries(bodies, tick, t)
    if robots is None:
        robots = _entries(bodies, tick, t)
    raw = m.get("cmds", _MISSING)
    cmds = () if raw is _MISSING else _relayed(raw, "poses")
    if len(m) != 4 + (raw is not _MISSING):
        _extras(m, _POSES_FIELDS, "poses")
    return PosesMsg(tick, t, robots, bodies, cmds)


_pose_slots = tuple(getattr(PoseMsg, name).__set__ for name in
                    ("tick", "t", "x", "y", "theta", "cmd_tick", "cmd_rx", "stale", "parked"))


def _pose_of(tick: int, t: float, x: float, y: float, theta: float, cmd_tick: int
             ) -> PoseMsg:
    """``PoseMsg(tick, t, x, y, theta, cmd_tick)``, its slots set directly (as
    :func:`_cmd_of` makes a command): the recorder made one a robot a tick."""
    pose = _new(PoseMsg)
    s_tick, s_t, s_x, s_y, s_theta, s_cmd_tick, s_rx, s_stale, s_parked = _pose_slots
    s_tick(pose, tick)
    s_t(pose, t)
    s_x(pose, x)
    s_y(pose, y)
    s_theta(pose, theta)
    s_cmd_tick(pose, cmd_tick)
    s_rx(pose, None)
    s_stale(pose, False)
    s_parked(pose, False)
    return pose


def _plain_entries(bodies: Mapping[Any, Any], tick: int, t: float) -> dict[str, PoseMsg] | None:
    """``poses``' entries if every one is as world puts it for a robot driven over a
    perfect link (``x``, ``y``, ``theta`` as floats, ``cmd_tick`` of at most ``tick``,
    nothing else), its id seen valid before and every position finite (their sum is
    finite unless one is not, or it overflows: then :func:`_entries` decides); None
    otherwise, so that :func:`_entries` finds the first refusal, as it would have."""
    known, total = _KNOWN_IDS, 0.0
    robots: dict[str, PoseMsg] = {}
    for r, body in bodies.items():
        if r not in known or type(body) is not dict or len(body) != 4:
            return None
        x, y, theta, cmd_tick = (body.get("x"), body.get("y"), body.get("theta"),
                                 body.get("cmd_tick"))
        if (type(x) is not float or type(y) is not float or type(theta) is not float
                or type(cmd_tick) is not int or not -1 <= cmd_tick <= tick):
            return None
        total += x + y + theta
        robots[r] = _pose_of(tick, t, x, y, theta, cmd_tick)
    return robots if total - total == 0.0 else None


def _entries(bodies: Mapping[Any, Any], tick: int, t: float) -> dict[str, PoseMsg]:
    """``poses``' entries, each checked field by field (:func:`_pose_body`)."""
    robots: dict[str, PoseMsg] = {}
    for r, body in bodies.items():
        _robot(r, "poses", "robots")
        if type(body) is not dict:
            raise Rejected("poses", f"robots.{r}", f"expected a map, got {_kind_of(body)}")
        own = sorted(_MESSAGE_FIELDS.intersection(body))  # they would stand for the message's
        if own:
            raise Rejected("poses", f"robots.{r}.{own[0]}", "not a field of an entry (the "
                           "message's own)")
        robots[r] = _pose_body(body, "poses", f"robots.{r}.", tick, t, depth=3)
    return robots


@dataclass(frozen=True, slots=True)
class NotesMsg:
    """``notes``: a record of the log (layout 2 on, :mod:`swarm.logs.layout`), not of the
    bus: what world noted of each robot's pose of tick k (``notes``: robot -> its entry
    of world's ``poses`` without ``x``, ``y``, ``theta``, which are the clock's)."""

    tick: int
    t: float
    notes: Mapping[str, PoseMsg]  # each at the origin: its position is the clock's


_NOTES_FIELDS = frozenset({"_v", "tick", "t", "notes"})
#: The fields a note may not carry: the message's own and the position (the clock's).
_NOT_NOTES = frozenset({"_v", "tick", "t", "x", "y", "theta"})


def decode_notes(data: bytes) -> NotesMsg:
    """``notes`` of a log: each robot's note checked as :func:`decode_poses` checks an
    entry's notes (one carrying a position or a message's field is refused)."""
    m = _unpack(data, "notes")
    tick = _tick(_get(m, "notes", "tick"), "notes", "tick", None)
    t = _time(_get(m, "notes", "t"), "notes", "t")
    notes: dict[str, PoseMsg] = {}
    for r, body in _robot_map(_get(m, "notes", "notes"), "notes", "notes").items():
        _robot(r, "notes", "notes")
        if type(body) is not dict:
            raise Rejected("notes", f"notes.{r}", f"expected a map, got {_kind_of(body)}")
        own = sorted(_NOT_NOTES.intersection(body))
        if own:
            raise Rejected("notes", f"notes.{r}.{own[0]}", "not a field of a note")
        notes[r] = _pose_body({**body, "x": 0.0, "y": 0.0, "theta": 0.0}, "notes",
                              f"notes.{r}.", tick, t, depth=3)
    _extras(m, _NOTES_FIELDS, "notes")
    return NotesMsg(tick, t, notes)


_CMD_FIELDS = frozenset({"_v", "tick", "t", "v_lin", "omega", "obs_tick", "rx", "law_fault"})
_LAW_FAULT_FIELDS = frozenset({"law", "reason"})
#: The longest law name and fault reason a command may carry (characters).
MAX_LAW_NAME, MAX_LAW_REASON = 200, 400


def _law_fault(value: Any, key: str, field: str) -> LawFault:
    if type(value) is not dict:
        raise Rejected(key, field, f"expected a map, got {_kind_of(value)}")
    law = _str(_get(value, key, "law", f"{field}."), key, f"{field}.law")
    reason = _str(_get(value, key, "reason", f"{field}."), key, f"{field}.reason")
    for name, text, most in (("law", law, MAX_LAW_NAME), ("reason", reason, MAX_LAW_REASON)):
        if not text or len(text) > most or not text.isprintable():
            raise Rejected(key, f"{field}.{name}", f"want 1 to {most} printable characters "
                           f"(got {len(text)})")
    if len(value) != 2:
        _extras(value, _LAW_FAULT_FIELDS, key, depth=2)
    return LawFault(law, reason)


def decode_cmd(data: bytes, robot: str, v_bound_mps: float, omega_bound_radps: float,
               tick_window: tuple[int, int] | None = None) -> CmdMsg:
    """``cmd/<robot>``; refuses |v_lin| > ``v_bound_mps`` or |omega| > ``omega_bound_radps``.

    The decoder never clamps: it returns what was sent or refuses it. The
    controllers saturate at their configured v_max/ω_max, so those are the
    natural bounds; pass looser ones (or ``math.inf``) to clamp in the model.

    A command in the layout a controller of this version puts (:mod:`swarm.bus.
    layouts`) whose values pass is read without a general decode; every other
    payload, and one of that layout whose values would not pass, goes through
    :func:`decode_cmd_fully`, which says why it is refused: the result is the same.
    """
    fields = command_fields(data)
    if fields is not None and robot in _KNOWN_IDS:
        tick, t, v, omega, obs_tick, rx = fields
        if (tick <= MAX_TICK and (tick_window is None
                                  or tick_window[0] <= tick <= tick_window[1])
                and obs_tick <= tick and t - t == 0.0 and t >= 0.0
                and v - v == 0.0 and abs(v) <= v_bound_mps
                and omega - omega == 0.0 and abs(omega) <= omega_bound_radps):
            if rx is None:
                return _cmd_of(tick, t, v, omega, obs_tick, None)
            if rx[1] - rx[1] == 0.0 and rx[1] >= 0.0:
                return _cmd_of(tick, t, v, omega, obs_tick, LinkRx(*rx))
    return decode_cmd_fully(data, robot, v_bound_mps, omega_bound_radps, tick_window)


def decode_cmd_fully(data: bytes, robot: str, v_bound_mps: float, omega_bound_radps: float,
                     tick_window: tuple[int, int] | None = None) -> CmdMsg:
    """:func:`decode_cmd` by the general path only: msgpack into a map, then each field
    checked (what decides every payload that is not of a controller's layout)."""
    key = _key("cmd", robot)
    m = _unpack(data, key)
    tick = _tick(_get(m, key, "tick"), key, "tick", tick_window)
    t = _time(_get(m, key, "t"), key, "t")
    v = _num(_get(m, key, "v_lin"), key, "v_lin")
    omega = _num(_get(m, key, "omega"), key, "omega")
    if abs(v) > v_bound_mps:
        raise Rejected(key, "v_lin", f"{v!r} m/s is beyond ±{v_bound_mps!r}")
    if abs(omega) > omega_bound_radps:
        raise Rejected(key, "omega", f"{omega!r} rad/s is beyond ±{omega_bound_radps!r}")
    obs_tick, rx = m.get("obs_tick", _MISSING), m.get("rx", _MISSING)
    fault = m.get("law_fault", _MISSING)
    msg = CmdMsg(tick, t, v, omega,
                 None if obs_tick is _MISSING else _prior_tick(obs_tick, key, "obs_tick", tick),
                 None if rx is _MISSING else _rx(rx, key, "rx"),
                 None if fault is _MISSING else _law_fault(fault, key, "law_fault"))
    if len(m) != 5 + (obs_tick is not _MISSING) + (rx is not _MISSING) + \
            (fault is not _MISSING):
        _extras(m, _CMD_FIELDS, key)
    return msg


_CMDS_FIELDS = frozenset({"_v", "tick", "t", "cmds", "last"})


def decode_cmds(data: bytes, tick_window: tuple[int, int] | None = None) -> CmdsMsg:
    """``cmds``: ``[[robot, bin], ...]``, at most :data:`MAX_ROBOTS` of them, and
    ``last`` (bool, optional: world's last of the run). Each ``bin`` is only carried
    here: the reader checks it as the ``cmd/<robot>`` payload it is
    (:func:`decode_cmd`), one by one, so one bad command costs only itself."""
    m = _unpack(data, "cmds")
    tick = _tick(_get(m, "cmds", "tick"), "cmds", "tick", tick_window)
    t = _time(_get(m, "cmds", "t"), "cmds", "t")
    cmds = _relayed(_get(m, "cmds", "cmds"), "cmds")
    last = _bool(m.get("last", False), "cmds", "last")
    if len(m) != 4 + ("last" in m):
        _extras(m, _CMDS_FIELDS, "cmds")
    return CmdsMsg(tick, t, cmds, last)


def _relayed(raw: Any, key: str) -> tuple[tuple[str, bytes], ...]:
    """A relay's ``cmds`` field (of ``cmds``, or of ``poses``): ``[[robot, bin], ...]``,
    at most MAX_ROBOTS of them, each ``bin`` only carried (see :func:`decode_cmds`)."""
    if type(raw) is not tuple:
        raise Rejected(key, "cmds", f"expected an array of [robot, bin], got "
                       f"{_kind_of(raw)}")
    if len(raw) > MAX_ROBOTS:
        raise Rejected(key, "cmds", f"{len(raw)} commands, over the cap of {MAX_ROBOTS}")
    cmds = []
    for i, entry in enumerate(raw):
        if type(entry) is not tuple or len(entry) != 2:
            raise Rejected(key, f"cmds[{i}]", f"expected [robot, bin], got {_arity(entry)}")
        robot = _robot(entry[0], key, f"cmds[{i}][0]")
        if type(entry[1]) is not bytes:
            raise Rejected(key, f"cmds[{i}][1]", f"expected bin, got {_kind_of(entry[1])}")
        cmds.append((robot, entry[1]))
    return tuple(cmds)


def _key(kind: str, robot: str) -> str:
    """``kind/robot`` for a valid id; a bad id is itself the rejection."""
    return f"{kind}/{_robot(robot, kind, 'key')}"


_PATH_FIELDS = frozenset({"_v", "t", "robot", "points"})


def decode_path(data: bytes, robot: str) -> PathMsg:
    """``path/<robot>``: the payload's ``robot`` must be the key's."""
    key = _key("path", robot)
    msg = _path(data, key)
    if msg.robot != robot:
        raise Rejected(key, "robot", f"{_show(msg.robot)} published on the key of {robot!r}")
    return msg


def decode_plan_reply(data: bytes) -> PathMsg:
    """The ``plan`` reply: the same payload as ``path/<robot>``."""
    return _path(data, "plan")


def _path(data: bytes, key: str) -> PathMsg:
    m = _unpack(data, key)
    t = _time(_get(m, key, "t"), key, "t")
    robot = _robot(_get(m, key, "robot"), key, "robot")
    raw = _get(m, key, "points")
    if type(raw) is not tuple or not raw:
        raise Rejected(key, "points", f"expected a non-empty array of [x, y], got {_arity(raw)}")
    points = tuple(_pair(p, key, f"points[{i}]") for i, p in enumerate(raw))
    _extras(m, _PATH_FIELDS, key)
    return PathMsg(t, robot, points)


def decode_event(data: bytes, kind: str, tick_window: tuple[int, int] | None = None) -> Event:
    """``event/<kind>``: ``t``, ``tick`` and a plain body (``done`` is checked fully too)."""
    key = _key("event", kind)
    m = _unpack(data, key)
    t = _time(_get(m, key, "t"), key, "t")
    tick = _tick(_get(m, key, "tick"), key, "tick", tick_window)
    if kind == "done":  # its distances may be +inf, which a plain body refuses
        _done(m, key, t, tick)
        _extras(m, _DONE_FIELDS, key)
    else:
        _extras(m, _EVENT_FIELDS, key)
    return Event(kind, t, tick, {k: v for k, v in m.items() if k not in _EVENT_FIELDS})


_EVENT_FIELDS = frozenset({"_v", "t", "tick"})


def decode_end(data: bytes, tick_window: tuple[int, int] | None = None) -> Event:
    """``lockstep/end``: ``t`` and ``tick`` (the run's last), nothing else; an
    :class:`Event` of kind ``end`` with an empty body."""
    key = "lockstep/end"
    m = _unpack(data, key)
    t = _time(_get(m, key, "t"), key, "t")
    tick = _tick(_get(m, key, "tick"), key, "tick", tick_window)
    _extras(m, _EVENT_FIELDS, key)
    return Event("end", t, tick, {})


def decode_done(data: bytes, tick_window: tuple[int, int] | None = None) -> DoneEvent:
    """``event/done``, typed."""
    key = "event/done"
    m = _unpack(data, key)
    t = _time(_get(m, key, "t"), key, "t")
    tick = _tick(_get(m, key, "tick"), key, "tick", tick_window)
    done = _done(m, key, t, tick)
    _extras(m, _DONE_FIELDS, key)
    return done


_DONE_FIELDS = frozenset({"_v", "t", "tick", "completed", "reason", "ticks", "sim_time_s",
                          "poses", "slots", "parked", "collisions", "min_separation_m",
                          "min_obstacle_clearance_m", "lockstep_wall_s", "parked_joiners",
                          "counts"})


def _done(m: Mapping[str, Any], key: str, t: float, tick: int) -> DoneEvent:
    def get(field: str) -> Any:
        return _get(m, key, field)

    wall = m.get("lockstep_wall_s")
    joiners = m.get("parked_joiners")
    counts = m.get("counts")
    return DoneEvent(
        t, tick, _bool(get("completed"), key, "completed"), _str(get("reason"), key, "reason"),
        _int(get("ticks"), key, "ticks", 0, MAX_TICK), _time(get("sim_time_s"), key, "sim_time_s"),
        _poses(get("poses"), key, "poses"), _slots(get("slots"), key, "slots"),
        _ids(get("parked"), key, "parked"), _collisions(get("collisions"), key),
        _distance(get("min_separation_m"), key, "min_separation_m"),
        _distance(get("min_obstacle_clearance_m"), key, "min_obstacle_clearance_m"),
        None if wall is None else _time(wall, key, "lockstep_wall_s"),
        () if joiners is None else _ids(joiners, key, "parked_joiners"),
        None if counts is None else _counts(counts, key))


def _distance(value: Any, key: str, field: str) -> float:
    """A finite distance (m), or +inf for "never measured"."""
    if type(value) is float and value == math.inf:
        return math.inf
    return _num(value, key, field)


def _collisions(value: Any, key: str) -> tuple[Collision, ...]:
    if type(value) is not tuple:
        raise Rejected(key, "collisions", f"expected an array, got {_kind_of(value)}")
    out = []
    for i, c in enumerate(value):
        field = f"collisions[{i}]"
        if type(c) is not dict:
            raise Rejected(key, field, f"expected a map, got {_kind_of(c)}")
        at = f"{field}."
        out.append(Collision(_tick(_get(c, key, "tick", at), key, f"{at}tick", None),
                             _time(_get(c, key, "time_s", at), key, f"{at}time_s"),
                             _robot(_get(c, key, "a", at), key, f"{at}a"),
                             _robot(_get(c, key, "b", at), key, f"{at}b")))
        _extras(c, _COLLISION_FIELDS, key, depth=3)
    return tuple(out)


_COLLISION_FIELDS = frozenset({"tick", "time_s", "a", "b"})


def _counts(value: Any, key: str) -> Mapping[str, int]:
    """``done``'s ``counts``: a key of the log -> how many messages world put on it."""
    if type(value) is not dict or len(value) > 4 * MAX_ROBOTS:
        raise Rejected(key, "counts", f"expected a map of at most {4 * MAX_ROBOTS} keys, "
                                      f"got {_arity(value)}")
    out = {}
    for name, n in value.items():
        if type(name) is not str or not 0 < len(name) <= 200:
            raise Rejected(key, "counts", f"a key is not a key of the log: {_show(name)}")
        out[name] = _int(n, key, f"counts[{_show(name)}]", 0, MAX_TICK)
    return out


#: The most bytes of a snapshot one ``state/<owner>`` message carries (its ``data``):
#: codec.STATE_PART_BYTES (a test pins the two together).
MAX_STATE_PART_BYTES = 16 * 1024
#: The most parts one snapshot may have: 64 MiB, far above a 10,000-robot world's.
MAX_STATE_PARTS = 4096
#: Deepest nesting of a snapshot's map (a delivery's command under a link's queue is 9;
#: a law's own state may add :data:`swarm.model.snapshot.MAX_LAW_STATE_DEPTH`).
MAX_STATE_DEPTH = 24
_STATE_PART_FIELDS = frozenset({"_v", "tick", "t", "part", "parts", "data"})


def decode_state_part(data: bytes, owner: str,
                      tick_window: tuple[int, int] | None = None) -> StatePart:
    """``state/<owner>`` (``owner``: the key's last chunk, ``world`` or a robot id)."""
    key = _key("state", owner)
    m = _unpack(data, key)
    tick = _tick(_get(m, key, "tick"), key, "tick", tick_window)
    t = _time(_get(m, key, "t"), key, "t")
    parts = _int(_get(m, key, "parts"), key, "parts", 1, MAX_STATE_PARTS)
    part = _int(_get(m, key, "part"), key, "part", 0, parts - 1)
    piece = _get(m, key, "data")
    if type(piece) is not bytes or not 0 < len(piece) <= MAX_STATE_PART_BYTES:
        raise Rejected(key, "data", f"expected bin of 1..{MAX_STATE_PART_BYTES} bytes, got "
                                    f"{_kind_of(piece)}")
    _extras(m, _STATE_PART_FIELDS, key)
    return StatePart(owner, tick, t, part, parts, piece)


def join_state(parts: list[StatePart]) -> StateMsg:
    """One snapshot from its parts (all of one owner and tick, ``0 .. parts − 1`` in
    order): its bytes are a msgpack map of the schema version, of plain values
    (numbers may be ±inf: a minimum not yet measured), nested at most
    :data:`MAX_STATE_DEPTH` deep."""
    first = parts[0] if parts else None
    key = f"state/{first.owner if first else '?'}"  # an owner its parts' decoder took
    if first is None or len(parts) != first.parts:
        raise Rejected(key, "parts", f"{len(parts)} of {first.parts if first else '?'} "
                                     "parts came")
    for k, p in enumerate(parts):
        if (p.owner, p.tick, p.parts, p.part) != (first.owner, first.tick, first.parts, k):
            raise Rejected(key, "part", f"part {p.part} of tick {p.tick} where part {k} of "
                                        f"tick {first.tick} was due")
    m = _unpack_any(b"".join(p.data for p in parts), key)
    if type(m) is not dict or m.get("_v") != SCHEMA_VERSION:
        got = _show(m.get("_v")) if type(m) is dict else _kind_of(m)
        raise Rejected(key, "_v", f"not a snapshot map of schema {SCHEMA_VERSION}: {got}")
    for name, value in m.items():
        _state_value(value, key, name, 2)
    return StateMsg(first.owner, first.tick, first.t,
                    {k: v for k, v in m.items() if k != "_v"})


def _state_value(value: Any, key: str, field: str, depth: int) -> None:
    """Like :func:`_plain`, ±inf taken (never NaN), :data:`MAX_STATE_DEPTH` deep."""
    kind = type(value)
    if value is None or kind is str or kind is int or kind is bool:
        return
    if kind is float:
        if math.isnan(value):
            raise Rejected(key, field, "NaN is no value of a snapshot")
        return
    if kind is not tuple and kind is not dict:
        raise Rejected(key, field, f"{_kind_of(value)} is not a plain msgpack value")
    if depth > MAX_STATE_DEPTH:
        raise Rejected(key, field, f"nested deeper than {MAX_STATE_DEPTH} levels")
    items = enumerate(value) if kind is tuple else value.items()
    for name, item in items:
        if type(name) is not str and kind is dict:
            raise Rejected(key, field, f"map key {_show(name)} is not a string")
        _state_value(item, key, f"{field}[{name}]" if kind is tuple else f"{field}.{name}",
                     depth + 1)


@dataclass(frozen=True, slots=True)
class Restore:
    """What a process of a fork starts from (``swarm up --from``: the launcher's file of
    it): its snapshot, and the clocks (by tick) a controller's snapshot names."""

    state: StateMsg
    clocks: Mapping[int, PoseTable]


_RESTORE_FIELDS = frozenset({"_v", "owner", "parts", "clocks"})
#: The largest restore file (bytes): a snapshot of the most parts, and clocks beside.
MAX_RESTORE_BYTES = MAX_STATE_PARTS * (MAX_STATE_PART_BYTES + 256) + 64 * MAX_PAYLOAD_BYTES


def decode_restore(data: bytes, owner: str) -> Restore:
    """A restore file of ``owner`` (``world`` or a robot): ``owner``, ``parts`` (the
    snapshot's ``state/<owner>`` payloads, as logged) and ``clocks`` (clock payloads),
    each checked by its own decoder."""
    key = _key("restore", owner)
    m = _unpack(data, key, MAX_RESTORE_BYTES)
    if _robot(_get(m, key, "owner"), key, "owner") != owner:
        raise Rejected(key, "owner", f"a snapshot of {_show(m['owner'])}, not of {owner}")
    raw_parts, raw_clocks = _get(m, key, "parts"), _get(m, key, "clocks")
    for name, raw in (("parts", raw_parts), ("clocks", raw_clocks)):
        if type(raw) is not tuple or not all(type(x) is bytes for x in raw):
            raise Rejected(key, name, f"expected an array of bin, got {_arity(raw)}")
    state = join_state([decode_state_part(p, owner) for p in raw_parts])
    clocks = {c.tick: c.poses for c in map(decode_clock, raw_clocks)}
    _extras(m, _RESTORE_FIELDS, key)
    return Restore(state, clocks)


_SNAPSHOT_FIELDS = frozenset({"_v", "t", "tick", "run", "config", "poses", "slots", "parked",
                              "live"})


def decode_snapshot(data: bytes) -> Snapshot:
    """The ``snapshot`` reply."""
    key = "snapshot"
    m = _unpack(data, key)
    run = _str(_get(m, key, "run"), key, "run")
    if _RUN.fullmatch(run) is None:
        raise Rejected(key, "run", f"not a run id: {_show(run)} (a key chunk: no / * $ ? #)")
    live = _get(m, key, "live")
    if type(live) is not tuple or len(live) > 2 * MAX_ROBOTS:  # controllers + other roles
        raise Rejected(key, "live", f"expected an array of role/robot tokens, got {_arity(live)}")
    snap = Snapshot(_time(_get(m, key, "t"), key, "t"),
                    _tick(_get(m, key, "tick"), key, "tick", None), run,
                    _str(_get(m, key, "config"), key, "config"),
                    _poses(_get(m, key, "poses"), key, "poses"),
                    _slots(_get(m, key, "slots"), key, "slots"),
                    _ids(_get(m, key, "parked"), key, "parked"),
                    tuple(_token(tok, key, f"live[{i}]") for i, tok in enumerate(live)))
    _extras(m, _SNAPSHOT_FIELDS, key)
    return snap


def _token(value: Any, key: str, field: str) -> str:
    role, sep, robot = _str(value, key, field).partition("/")
    if not sep:
        raise Rejected(key, field, f"expected role/robot, got {_show(value)}")
    _robot(role, key, field)
    _robot(robot, key, field)
    return value  # type: ignore[no-any-return]  # _str above has checked it is a str


_SPAWN_FIELDS = frozenset({"_v", "id", "start", "d", "phi", "session", "mark"})
#: The longest ``mark`` of a spawn request (characters; ``hand_out`` writes
#: "<pid> <time>\n"). A str, not bin: a world of a release before the field ignores it
#: as the plain unknown field it is to that world.
MAX_SPAWN_MARK_CHARS = 64


def decode_spawn_request(data: bytes, robot: str) -> SpawnRequest:
    """The payload of a ``spawn/<robot>`` query: its ``id`` must be the key's ``robot``
    (world reads whom to add from the key, which the ACL grants each identity for its
    own id only). Refusals count under the key kind ``spawn``, whatever the robot."""
    key = "spawn"
    m = _unpack(data, key)
    asked = _robot(_get(m, key, "id"), key, "id")
    if asked != robot:
        raise Rejected(key, "id", f"{_show(asked)} asked on the key of "
                                  f"{_show(_robot(robot, key, 'key'))}")
    session = m.get("session", "")
    if type(session) is not str or _SESSION.fullmatch(session) is None:
        raise Rejected(key, "session", f"not a zenoh id: {_show(session)} (want 0-32 "
                                       "hex digits)")
    mark = m.get("mark", "")
    if type(mark) is not str:
        raise Rejected(key, "mark", f"expected a str, got {_kind_of(mark)}")
    if len(mark) > MAX_SPAWN_MARK_CHARS:
        raise Rejected(key, "mark", f"{len(mark)} characters, over the "
                                    f"{MAX_SPAWN_MARK_CHARS}-character limit")
    req = SpawnRequest(asked, _pose(_get(m, key, "start"), key, "start"),
                       _positive(_get(m, key, "d"), key, "d"),
                       _num(_get(m, key, "phi"), key, "phi"), session, mark)
    _extras(m, _SPAWN_FIELDS, key)
    return req


_SESSION = re.compile(r"[0-9a-f]{0,32}")


_SPAWN_REPLY_FIELDS = frozenset({"_v", "ok", "rejoin", "tick", "reason"})


def decode_spawn_reply(data: bytes) -> SpawnReply:
    """The ``spawn`` reply: ``ok`` needs ``rejoin`` and ``tick``; a refusal, ``reason``."""
    key = "spawn reply"
    m = _unpack(data, key)
    if _bool(_get(m, key, "ok"), key, "ok"):
        reply = SpawnReply(True, _bool(_get(m, key, "rejoin"), key, "rejoin"),
                           _tick(_get(m, key, "tick"), key, "tick", None))
    else:
        reply = SpawnReply(False, reason=_str(_get(m, key, "reason"), key, "reason"))
    _extras(m, _SPAWN_REPLY_FIELDS, key)
    return reply


# -- counting rejections ---------------------------------------------------------
#: Report hook: (key kind, source, rejections since the last report, the latest one).
Report: TypeAlias = Callable[[str, str, int, Rejected], None]


class RejectCounter:
    """Counts rejected payloads per (key kind, source); reports each pair rate-limited.

    ``count`` reports a pair's first rejection at once, then at most one per
    ``interval_s`` of ``clock`` (injectable; monotonic wall time by default),
    carrying how many came since the previous report; ``flush`` reports what
    is still pending. A flood of new pairs cannot grow it without bound: past
    ``max_pairs`` the rest are counted under ``("*", "*")``. Thread-safe
    (zenoh callbacks and a node's loop may share one).
    """

    def __init__(self, report: Report, interval_s: float = 10.0,
                 clock: Callable[[], float] = time.monotonic, max_pairs: int = 1024) -> None:
        self._report = report
        self._interval_s = interval_s
        self._clock = clock
        self._max_pairs = max_pairs
        self._lock = threading.Lock()
        self.totals: dict[tuple[str, str], int] = {}
        self._pending: dict[tuple[str, str], tuple[int, Rejected]] = {}
        self._last_report: dict[tuple[str, str], float] = {}

    def count(self, exc: Rejected, source: str = "") -> None:
        """Count one rejection of ``exc.key`` from ``source`` (a node or zenoh id, or "")."""
        # keep a copy without traceback: the frames of the caller must not live on
        # (they may hold a zenoh query, which is answered only once it is freed)
        exc = Rejected(exc.key, exc.field, exc.reason)
        pair = (exc.key, source)
        with self._lock:
            if pair not in self.totals and len(self.totals) >= self._max_pairs:
                pair = ("*", "*")
            self.totals[pair] = self.totals.get(pair, 0) + 1
            pending = self._pending.get(pair, (0, exc))[0] + 1
            now = self._clock()
            last = self._last_report.get(pair)
            if last is not None and now - last < self._interval_s:
                self._pending[pair] = (pending, exc)
                return
            self._pending.pop(pair, None)
            self._last_report[pair] = now
        self._report(pair[0], pair[1], pending, exc)

    def flush(self) -> None:
        """Report every pair with rejections not reported yet."""
        with self._lock:
            pending, self._pending = self._pending, {}
            now = self._clock()
            for pair in pending:
                self._last_report[pair] = now
        for (key, source), (n, exc) in pending.items():
            self._report(key, source, n, exc)


# -- the rejection reports -------------------------------------------------------
@dataclass(frozen=True, slots=True)
class RejectedReport:
    """``rejected/<node>``: how many payloads ``node`` has refused so far, per key kind
    (``totals``, cumulative: each report supersedes the last), and the latest reason."""

    t: float
    node: str
    totals: Mapping[str, int]
    reason: str


_REJECTED_FIELDS = frozenset({"_v", "t", "node", "totals", "reason"})


#: Largest ``rejected/<node>`` report (bytes): a node's counts of at most 1,025 key
#: kinds (≈ 85 kB, :class:`RejectCounter`) and a reason of one line (≤ 602 characters
#: from a :class:`Rejected`). A report is counts, not a carrier: 1 MB reports grew a
#: run's log by 100 MB/s and the launcher's inbox without bound.
MAX_REJECTED_BYTES = 128 * 1024
#: Longest ``reason`` of a report (characters): one refusal, one line.
MAX_REASON_CHARS = 1000


def decode_rejected(data: bytes, node: str) -> RejectedReport:
    """``rejected/<node>`` (``node``: the key's last chunk), at most
    :data:`MAX_REJECTED_BYTES`, its ``reason`` at most :data:`MAX_REASON_CHARS`."""
    key = _key("rejected", node)
    if len(data) > MAX_REJECTED_BYTES:
        raise Rejected(key, "payload", f"{len(data)} bytes, over the {MAX_REJECTED_BYTES}-"
                                       "byte limit of a report")
    m = _unpack(data, key)
    t = _time(_get(m, key, "t"), key, "t")
    sender = _robot(_get(m, key, "node"), key, "node")
    if sender != node:
        raise Rejected(key, "node", f"{_show(sender)} reported on another node's key")
    raw = _get(m, key, "totals")
    if type(raw) is not dict or len(raw) > 1024:
        raise Rejected(key, "totals", f"expected a map of at most 1024 keys, got {_arity(raw)}")
    totals = {_str(k, key, "totals"): _int(v, key, f"totals[{_show(k)}]", 0, MAX_TICK)
              for k, v in raw.items()}
    reason = _str(_get(m, key, "reason"), key, "reason")
    if len(reason) > MAX_REASON_CHARS or "\n" in reason:
        raise Rejected(key, "reason", f"not one line of at most {MAX_REASON_CHARS} "
                                      "characters")
    report = RejectedReport(t, sender, totals, reason)
    _extras(m, _REJECTED_FIELDS, key)
    return report


def decode_for_key(leaf: list[str], data: bytes) -> object:
    """Decode a payload by the parts of its key after the run prefix (``["cmd", "f1"]``):
    what the recorder and the viewer check before they use a payload of the bus.
    Commands are checked for finiteness only. ``pose/<robot>`` is refused: world never
    puts it (it is a channel of the log, which the recorder writes from ``poses``)."""
    match leaf:
        case ["clock"]:
            return decode_clock(data)
        case ["pose", _]:
            raise Rejected(_one_line("/".join(leaf), 60), "key",
                           "not a key of the bus (world sends poses)")
        case ["poses"]:
            return decode_poses(data)
        case ["cmd", robot]:
            return decode_cmd(data, robot, math.inf, math.inf)
        case ["cmds"]:
            return decode_cmds(data)
        case ["path", robot]:
            return decode_path(data, robot)
        case ["event", kind]:
            return decode_event(data, kind)
        case ["lockstep", "end"]:
            return decode_end(data)
        case ["lockstep", "view"]:
            return decode_clock(data)
        case ["rejected", node]:
            return decode_rejected(data, node)
        case ["state", owner]:
            return decode_state_part(data, owner)
    raise Rejected(_one_line("/".join(leaf), 60), "key", "not a key of the run")
