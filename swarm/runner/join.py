"""``swarm join``: a follower process started by hand against a running swarm.

It connects to the run's router (a ``--secure`` run's folder: with a spare
identity it hands out to itself, :func:`identity`), fetches world's snapshot
(effective config, map, formation, current poses and tick), subscribes, asks world
to spawn its robot (on ``spawn/<robot>``), announces itself, and is in the lockstep
from the next tick. A request world refuses (a robot there, an obstacle, outside
the map, a taken id, a taken slot) ends with one line giving world's reason and exit
code 2.

``--slot auto`` picks the first free slot of a wedge behind the leader: ranks
1.2 m apart, in each rank the offsets 0, +1.2, −1.2, +2.4, −2.4 m across; a
slot is free when it is at least 1.0 m (or the followers' repulsion range, if
larger) from every other follower's slot, the config's joins still to come
included, and from the leader (the formation must stay a force equilibrium: robots
repel inside 0.8 m, and world refuses a slot that close to another).
"""

from __future__ import annotations

import itertools
import json
import math
import re
import sys
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zenoh

from swarm.bus.codec import encode
from swarm.bus.keys import Keys
from swarm.bus.messages import (
    Rejected,
    Snapshot,
    decode_snapshot,
    decode_spawn_reply,
    run_flag_refusal,
)
from swarm.bus.security import (
    CA_FILE,
    ISSUED_DIR,
    SecureConnectError,
    give_back,
    hand_out,
    is_returned,
    mark_returned,
    own_mark,
    spare_identities,
    write_private,
)
from swarm.bus.session import zenoh_reason
from swarm.config import ConfigError, law_spec, parse_config, to_scenario
from swarm.model.scenario import RESERVED_IDS, ROBOT_ID_PATTERN, Scenario, Slot
from swarm.nodes.base import Node, NodeStopped, block_signals

AUTO_SPACING_M = 1.2
AUTO_MIN_GAP_M = 1.0


class JoinError(Exception):
    """The join cannot go ahead: one line, exit code 2."""


@dataclass(frozen=True)
class JoinOptions:
    """A join: where to (a run folder or endpoint, and a run id), the start pose
    (x m, y m, θ rad), the slot (``d`` m, ``phi`` rad, or ``auto_slot``), the robot id."""

    target: str
    start: tuple[float, float, float]
    run: str | None = None
    d: float | None = None
    phi: float | None = None
    auto_slot: bool = False
    robot: str | None = None
    seed: int | None = None
    zenoh_config: str | None = None
    law: str | None = None  # the run's [laws] default if None


def auto_slot(slots: Mapping[str, Sequence[float]],
              usable: Callable[[float, float], bool] = lambda _d, _phi: True,
              gap_m: float = AUTO_MIN_GAP_M) -> tuple[float, float]:
    """The first free slot of the wedge (see the module docstring), at least ``gap_m``
    from every slot of ``slots`` (robot -> (d, phi)) and from the leader, that is
    ``usable`` (d, phi): one world would take, clear of the map's edge and obstacles at
    the goal."""
    taken = [(-d * math.cos(phi), d * math.sin(phi)) for d, phi in slots.values()]
    taken.append((0.0, 0.0))  # the leader itself
    for rank in range(1, 50):
        back = AUTO_SPACING_M * rank
        for k in (0, 1, -1, 2, -2):
            x, y = -back, k * AUTO_SPACING_M
            if all(math.hypot(x - a, y - b) >= gap_m for a, b in taken):
                d, phi = math.hypot(x, y), math.atan2(y, -x)
                if usable(d, phi):
                    return d, phi
    raise JoinError("no free slot in 50 ranks")


def parse_start(text: str) -> tuple[float, float, float]:
    try:
        x, y, theta = (float(v) for v in text.split(","))
    except ValueError:
        raise JoinError(f"--start: expected X,Y,THETA (got {text!r})") from None
    if not all(math.isfinite(v) for v in (x, y, theta)):
        raise JoinError(f"--start: must be finite (got {text!r})")
    return x, y, theta


def resolve_target(target: str, run: str | None) -> tuple[str, str | None]:
    """(endpoint, run id or None) from a run folder or an endpoint."""
    if run is not None and (refusal := run_flag_refusal(run)) is not None:
        raise JoinError(refusal)
    folder = Path(target)
    if (folder / "run.json").exists():
        info = read_run_info(folder)
        return info["endpoint"], run or info["run_id"]
    if re.fullmatch(r"[a-z][a-z0-9-]*/[^/].*:\d+", target) and not folder.exists():
        return target, run
    raise JoinError(f"{target}: neither a running swarm's folder (no run.json) "
                    "nor an endpoint like tcp/127.0.0.1:7447")


def read_run_info(folder: Path) -> dict[str, Any]:
    """The ``run.json`` a launcher wrote in ``folder``: at least its endpoint and run id."""
    path = folder / "run.json"
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) else str(exc)
        raise JoinError(f"{path}: not a run's run.json ({reason})") from None
    if not isinstance(info, dict) or not all(
            isinstance(info.get(k), str) for k in ("endpoint", "run_id")):
        raise JoinError(f"{path}: not a run's run.json (no endpoint and run_id)")
    return info


def fetch_snapshot(node_session: zenoh.Session, run: str | None) -> Snapshot:
    """World's snapshot of the run (of the only run on the router, if ``run`` is None)."""
    key = f"swarm/{run}/snapshot" if run else "swarm/*/snapshot"
    replies: list[Snapshot] = []
    for _attempt in range(3):
        for r in node_session.get(key, timeout=3.0):
            if r.ok is None:
                continue
            try:
                replies.append(decode_snapshot(r.ok.payload.to_bytes()))
            except Rejected as exc:
                raise JoinError(f"world's snapshot is not valid: {exc}") from None
        if replies:
            break
    if not replies:
        raise JoinError(f"no running swarm answered on {key}")
    if len(replies) > 1:
        raise JoinError("several runs on this router, pick one with --run: "
                        + ", ".join(sorted(r.run for r in replies)))
    return replies[0]


def choose_slot(args: JoinOptions, snap: Snapshot, robot: str, sc: Scenario) -> Slot:
    """A parked robot's own slot, the first free one (``--slot auto``: one that world
    would take, of scenario ``sc``) or ``--d/--phi``."""
    slots = snap.slots
    if robot in slots and robot in snap.parked:
        d, phi = slots[robot]
    elif args.auto_slot:
        # here, not at the top: numpy (of the map's index) starts a thread, and this
        # module is imported before a joiner blocks its signals (tests/unit/test_layers)
        from swarm.model.controllers import map_indexes
        from swarm.model.formation import slot_refusal
        obstacles, _grid = map_indexes(sc.map)
        # the config's slots too: a scheduled join still to come holds its own already
        d, phi = auto_slot({**sc.slot_map(), **slots}, lambda d, phi: slot_refusal(
            sc.leader_goal, d, phi, sc.map.bounds, obstacles, sc.map.robot_radius_m) is None,
            gap_m=max(AUTO_MIN_GAP_M, sc.apf.eps0_robot))
    elif args.d is None or args.phi is None:
        raise JoinError(f"{robot!r} is not a parked robot of this run: give --d and "
                        "--phi, or --slot auto")
    else:
        d, phi = args.d, args.phi
    if not d > 0:
        raise JoinError(f"--d: must be > 0 (got {d})")
    return Slot(d, phi)


def ask_to_spawn(node: Node, start: tuple[float, float, float], slot: Slot, run: str,
                 mark: str | None = None) -> None:
    """Ask world to add ``node.robot`` at ``start`` (on ``spawn/<robot>``, saying which
    session asks, and ``mark``: the handed-out mark this join made, if it made one);
    raises JoinError on a refusal."""
    body: dict[str, object] = {"id": node.robot, "start": list(start), "d": slot.d,
                               "phi": slot.phi, "session": str(node.session.info.zid())}
    if mark:  # a world far behind its queue tells this request from a newer join's
        body["mark"] = mark
    request = encode(body)
    replies = [r.ok.payload.to_bytes()
               for r in node.session.get(node.keys.spawn(node.robot), payload=request,
                                         timeout=5.0)
               if r.ok is not None]
    if not replies:
        raise JoinError("world did not answer the spawn request")
    try:
        answer = decode_spawn_reply(replies[0])
    except Rejected as exc:
        raise JoinError(f"world's answer is not valid: {exc}") from None
    if not answer.ok:
        raise JoinError(f"world refused {node.robot}: {answer.reason}")
    what = "rejoined as" if answer.rejoin else "joined as"
    print(f"swarm join: {what} {node.robot} (d = {slot.d:.3f} m, phi = {slot.phi:.4f} rad) "
          f"from tick {answer.tick} of run {run}", flush=True)


@dataclass(frozen=True)
class JoinIdentity:
    """Who a join is on the bus: its zenoh config (None: a plain session), its name
    (None: the next free ``jN``), and the secrets folder if this join handed the spare
    identity out itself (it gives it back if no robot is added under it)."""

    conf: str | None
    name: str | None
    handed_out: Path | None = None


def identity(args: JoinOptions) -> JoinIdentity:
    """``--zenoh-config`` (with ``--id``); for a ``--secure`` run's folder, one of its
    spare joiner identities ``jN`` handed out to this join (or the one of ``--id``:
    one handed out to you, or a parked robot's own, to drive it again); else none."""
    if args.zenoh_config:
        if args.robot is None:
            raise JoinError("--zenoh-config: give --id too (the identity's name)")
        return JoinIdentity(args.zenoh_config, args.robot)
    folder = Path(args.target)
    if not (folder / "run.json").exists() or not read_run_info(folder).get("secure"):
        return JoinIdentity(None, args.robot)
    secrets = folder / "secrets"
    spare = spare_identities(secrets)
    if args.robot is not None:
        conf = secrets / f"{args.robot}.json5"
        if not conf.exists():
            raise JoinError(f"--id: this secure run has no identity {args.robot!r} "
                            f"(no {conf})")
        mine = args.robot in spare and hand_out(secrets, args.robot) is not None
        return JoinIdentity(str(conf), args.robot, secrets if mine else None)
    name = hand_out(secrets)
    if name is None:
        returned = [n for n in spare if is_returned(secrets, n)]
        back = (f"; {', '.join(returned)} came back, whose robots are in the run (only "
                "--id jN takes those)") if returned else ""
        raise JoinError(f"every spare joiner identity of this secure run has been handed "
                        f"out ({len(spare)}: {', '.join(spare) or 'none made'}); --id jN "
                        f"uses one you were given{back}")
    return JoinIdentity(str(secrets / f"{name}.json5"), name, secrets)


def plain_hand_out_in_use(args: JoinOptions, ident: JoinIdentity, snap: Snapshot) -> bool:
    """Whether a plain join (no ``--id``) was handed a spare identity whose robot is in
    the run already: a spawn under it would drive that robot, where it is, its slot
    unchecked. World's marks can say otherwise for a moment: a join that lost the
    identity to one of ``--id`` gives back the mark the winner's robot went on under,
    and world marks a squatter's identity returned only once it has parked it."""
    return args.robot is None and ident.handed_out is not None and \
        (ident.name in snap.poses or ident.name in snap.parked)


def hand_out_folder(run_dir: Path, out: Path) -> str:
    """Hand out the next spare identity of the ``--secure`` run in ``run_dir`` to someone
    on another host: mark it handed out, and write what they need into the new folder
    ``out`` (0700): ``ca.pem``, ``jN.key``, ``jN.pem`` and ``jN.json5`` (0600), the config's
    paths pointing into ``out``. Returns its name. They join with ``swarm join ENDPOINT
    --run RUN --zenoh-config out/jN.json5 --id jN`` (docs/security.md)."""
    if not (run_dir / "run.json").exists() or not read_run_info(run_dir).get("secure"):
        raise JoinError(f"--hand-out: {run_dir} is no --secure run's folder (its run.json)")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise JoinError(f"--hand-out: {out} exists and is not an empty folder")
    secrets = run_dir / "secrets"
    name = hand_out(secrets)
    if name is None:
        raise JoinError("--hand-out: every spare joiner identity of this run has been handed "
                        "out")
    try:
        out.mkdir(mode=0o700, parents=True, exist_ok=True)
        for file in (CA_FILE, f"{name}.key", f"{name}.pem"):
            write_private(out / file, (secrets / file).read_bytes())
        conf = (secrets / f"{name}.json5").read_text(encoding="utf-8")
        write_private(out / f"{name}.json5",
                      conf.replace(str(secrets.resolve()), str(out.resolve())).encode())
    except OSError as exc:
        give_back(secrets, name)
        raise JoinError(f"--hand-out: {out}: {exc.strerror}") from None
    return name


def _connect(args: JoinOptions, conf: str | None, endpoint: str, run: str | None) -> Node:
    if conf is not None:
        try:
            zenoh.Config.from_file(conf)  # a config that cannot be read is no lost swarm
        except zenoh.ZError as exc:
            raise JoinError(f"--zenoh-config: {conf}: {zenoh_reason(exc)}") from None
    try:
        return Node.open("follower", "", run or "_", "client", [endpoint], [], conf)
    except SecureConnectError as exc:
        raise JoinError(str(exc)) from None
    except zenoh.ZError:
        raise JoinError(f"cannot reach a swarm at {endpoint} (is the run still going?)") \
            from None


def default_joiner_id(in_run: Iterable[str], scheduled: Iterable[str]) -> str:
    """The first free ``j1``, ``j2``, ...: no robot of the run's, and none a scheduled
    join of the config will take (world refuses those)."""
    taken = {*in_run, *scheduled}
    return next(f"j{n}" for n in itertools.count(1) if f"j{n}" not in taken)


def _join(args: JoinOptions) -> None:
    """Connect, fetch the snapshot, choose the slot, and drive the robot until the end."""
    if not args.auto_slot and (args.d is None or args.phi is None) and args.robot is None:
        raise JoinError("give --d and --phi, or --slot auto")
    if args.robot is not None and (re.fullmatch(ROBOT_ID_PATTERN, args.robot) is None
                                   or args.robot in RESERVED_IDS):
        raise JoinError(f"--id: {args.robot!r} is no follower id (1-64 letters, digits or _, "
                        f"none of {', '.join(RESERVED_IDS)})")
    endpoint, run = resolve_target(args.target, args.run)
    ident = identity(args)
    added = False  # a robot under ident's name: the identity is the joiner's now

    def spawn() -> None:
        nonlocal added
        mark = None if ident.handed_out is None or ident.name is None else \
            own_mark(ident.handed_out / ISSUED_DIR, ident.name)
        ask_to_spawn(node, args.start, slot, snap.run,
                     None if mark is None else mark.decode("ascii", "replace"))
        added = True

    try:
        node = _connect(args, ident.conf, endpoint, run)
        try:
            snap = fetch_snapshot(node.session, run)
            node.keys = Keys(snap.run)  # now we know which run we are joining
            try:
                cfg = parse_config(tomllib.loads(snap.config), "world's snapshot")
            except (ConfigError, tomllib.TOMLDecodeError) as exc:
                raise JoinError(str(exc)) from None
            sc = to_scenario(cfg)
            if plain_hand_out_in_use(args, ident, snap):
                assert ident.handed_out is not None and ident.name is not None
                issued = ident.handed_out / ISSUED_DIR
                # its own claim; one world gave back and a --id join made since stays
                mark_returned(issued, ident.name, own_mark(issued, ident.name) or b"")
                raise JoinError(f"the spare identity handed out, {ident.name}, has a robot "
                                f"in the run already (only swarm join --id {ident.name} "
                                "drives it); join again for the next")
            node.robot = ident.name or default_joiner_id(snap.poses, sc.scheduled_join_ids)
            slot = choose_slot(args, snap, node.robot, sc)
            seed = cfg.sim.seed if args.seed is None else args.seed
            from swarm.model.laws.contract import LawError
            from swarm.model.runtime import follower_observer
            try:  # built before the spawn request: a law that cannot be had joins nothing
                controller = follower_observer(sc, node.robot, seed, slot,
                                               law_spec(cfg, args.law, {}))
            except LawError as exc:
                raise JoinError(f"--law: {exc}") from None
            from swarm.nodes.controller import control_loop
            control_loop(node, controller, spawn, snapshot_every=sc.snapshot_every_ticks)
        finally:
            node.close()
    finally:
        if ident.handed_out is not None and ident.name is not None and not added:
            # no robot of it: the next join's (give_back takes this join's own mark only,
            # none once it is marked returned above)
            give_back(ident.handed_out, ident.name)


def run_join(args: JoinOptions) -> int:
    """Join the run; exit code 0 when the run ends, 2 on a refusal, 1 if stopped."""
    block_signals()
    try:
        _join(args)
    except JoinError as exc:
        print(f"swarm join: error: {exc}", file=sys.stderr)
        return 2
    except NodeStopped as exc:
        if not exc.ok:
            print(f"swarm join: stopped: {exc}", file=sys.stderr)
            return 1
    return 0
