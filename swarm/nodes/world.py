"""The world node: owns the true poses and the clock; the lockstep's pacemaker.

Tick k: add the robots joining now, check collisions, publish ``clock`` (k, t_k
and all poses of tick k), then ``poses`` (every robot's pose and note: the
recorder writes each robot's ``pose/<robot>`` from it); stop with
``event/done`` when the run is over (:meth:`Lockstep.ending`); otherwise wait
until a command for tick k has arrived from every controller that is required
(live, and live since before clock k went out), apply what the simulated
network delivered, integrate eq. (1) to k + 1, and go on.

A controller whose liveliness token goes is not waited for: its robot is
parked (held still, still an obstacle for the others) and the event logged.
If its token comes back (a restarted process with the same id) the robot is
driven again from the next clock on. A robot can also be added by a spawn
request (``swarm join``, on ``spawn/<robot>``), answered from this loop at a tick
boundary, under the rules of :mod:`swarm.nodes.admission` and the model's own.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zenoh

from swarm.bus.codec import (
    clock_msg,
    cmds_msg,
    encode,
    end_msg,
    event_msg,
    poses_bytes_max,
    poses_msg,
    state_msgs,
)
from swarm.bus.messages import (
    MAX_PAYLOAD_BYTES,
    MAX_ROBOTS,
    Rejected,
    decode_cmd,
    decode_restore,
    decode_spawn_request,
    is_robot_id,
)
from swarm.bus.session import LOW_LATENCY_MESSAGE_MAX, low_latency_refusal, publisher
from swarm.config import Config, config_toml, to_scenario
from swarm.files import write_json_atomic
from swarm.model.lockstep import Lockstep, run_lockstep
from swarm.model.scenario import Slot
from swarm.model.snapshot import SnapshotError
from swarm.nodes.admission import Admission, session_of
from swarm.nodes.base import STARTUP_TIMEOUT_S, Inbound, Local, Node, NodeStopped
from swarm.pacing import Pacer

#: How often world copies its clock to ``lockstep/view``, for the launcher's live view
#: (s of wall time, at most). The launcher used to take every clock from the router:
#: in a run without a recorder that was the one message a tick through the router,
#: and the lockstep ran about 10 % faster without it (docs/benchmarks.md). 20 a second:
#: the view redraws at 4, and the sim time of a process-exit notice stays as close.
VIEW_EVERY_S = 0.05
#: After "done", how long world waits for the controllers to leave and for every
#: answer to the final clock that is due (s). A controller's token gone is no sign that
#: its answer will not come: zenoh may deliver a token's end before a command put just
#: before it (the token's end can come by the router, the command by the direct link).
#: World had waited 0.5 s more once the last token was gone, and a loaded machine
#: (four test workers) lost three pools' final answers so: the log's last ``cmds``
#: missed 20 of 34 robots. Only an answer that never comes (its controller killed at
#: the run's last tick) costs the whole wait.
DRAIN_S = 3.0
#: The largest command payload world takes (bytes): a controller's is ≈ 100 bytes;
#: a bigger one is refused (it would crowd every other command out of a ``cmds``).
MAX_CMD_BYTES = 4096
#: The bytes of entries one ``cmds`` message carries at most (half the payload
#: limit), an entry counted as its payload, its robot id and RELAY_ENTRY_BYTES.
RELAY_BYTES = MAX_PAYLOAD_BYTES // 2
RELAY_ENTRY_BYTES = 8
#: The relay rides in the tick's ``poses`` (one message, not two) when ``poses`` with it
#: is sure to be at most this long: what a low-latency link carries, so that no run's
#: largest message grows (:func:`~swarm.bus.session.low_latency_refusal`). At exp7 the
#: second message a tick cost world's put, the router's forward and the recorder's
#: receive: docs/benchmarks.md.
POSES_RELAY_MAX = LOW_LATENCY_MESSAGE_MAX
#: What the relay adds to ``poses`` beyond its entries' relay costs (:func:`relay_cost`,
#: each more than its msgpack): the field's name and the array's header.
POSES_RELAY_FIELD_BYTES = 10
#: A command faster than this many times its robot's limits is no command of a
#: controller of this run (they saturate at the limits): refused, not clamped.
PHYSICAL_FACTOR = 10.0
#: Roles whose liveliness tokens world knows.
ROLES = ("world", "planner", "leader", "follower", "recorder")


def relay_batches(entries: list[tuple[str, bytes]]) -> list[list[tuple[str, bytes]]]:
    """``entries`` (robot, command payload) in order, cut into the ``cmds`` messages
    that carry them: at most :data:`RELAY_BYTES` of entries and MAX_ROBOTS entries
    each, so that every message stays under the payload limit."""
    batches: list[list[tuple[str, bytes]]] = []
    batch: list[tuple[str, bytes]] = []
    size = 0
    for robot, data in entries:
        cost = relay_cost(robot, data)
        if batch and (size + cost > RELAY_BYTES or len(batch) >= MAX_ROBOTS):
            batches.append(batch)
            batch, size = [], 0
        batch.append((robot, data))
        size += cost
    if batch:
        batches.append(batch)
    return batches


def relay_rides(poses_bytes: int, relayed_bytes: int) -> bool:
    """Whether a relay of ``relayed_bytes`` (its entries' :func:`relay_cost`) rides in
    a ``poses`` of at most ``poses_bytes`` bytes without it (:func:`poses_bytes_max`):
    ``poses`` with it is then at most POSES_RELAY_MAX bytes."""
    return poses_bytes + relayed_bytes + POSES_RELAY_FIELD_BYTES <= POSES_RELAY_MAX


def relay_cost(robot: str, data: bytes) -> int:
    """What one relayed command counts against :data:`RELAY_BYTES`."""
    return len(data) + len(robot) + RELAY_ENTRY_BYTES


@dataclass(frozen=True, slots=True)
class CmdKey:
    """What world keeps of one robot's ``cmd/<robot>`` key, so that a command costs it
    no string work: the robot, the key kind (``cmd/<robot>``, its counts' and
    refusals' name), the bounds a command of it is held to (:data:`PHYSICAL_FACTOR`
    times the robot's limits) and what its entry of a ``cmds`` costs beside its payload
    (:func:`relay_cost`)."""

    robot: str
    kind: str
    v_bound_mps: float
    omega_bound_radps: float
    relay_bytes: int

    @classmethod
    def of(cls, robot: str, v_max_mps: float, omega_max_radps: float) -> CmdKey:
        return cls(robot, f"cmd/{robot}", PHYSICAL_FACTOR * v_max_mps,
                   PHYSICAL_FACTOR * omega_max_radps, relay_cost(robot, b""))


def role_of(robot: str) -> str:
    return "leader" if robot == "leader" else "follower"


def restored_lockstep(cfg: Config, seed: int, hold_open_s: float, restore: str) -> Lockstep:
    """World's lockstep from its part of a fork's snapshot (the file the launcher wrote,
    ``swarm.runner.fork``); a :class:`NodeStopped` naming the file if it cannot be."""
    try:
        data = Path(restore).read_bytes()
        snapshot = decode_restore(data, "world")
        lockstep = Lockstep.restored(to_scenario(cfg), seed, snapshot.state.state, hold_open_s)
        lockstep.take_history(snapshot.clocks)
        return lockstep
    except (OSError, Rejected, SnapshotError) as exc:
        raise NodeStopped(f"{restore}: {exc}") from None


class WorldNode:
    def __init__(self, node: Node, cfg: Config, rate: float | None, expect: list[str],
                 seed: int, hold_open_s: float = 0.0, outcome: str | None = None,
                 issued: str | None = None, restored: Lockstep | None = None,
                 pools: tuple[tuple[str, ...], ...] = ()) -> None:
        self.node = node
        self.outcome = outcome
        self.cfg = cfg
        self.pace = Pacer(rate)
        self.expect = expect  # tokens ("role/robot") that must be up before tick 0
        self.lockstep = Lockstep(to_scenario(cfg), seed, hold_open_s=hold_open_s) \
            if restored is None else restored  # a fork's (restored_lockstep)
        self.admission = Admission(None if issued is None else Path(issued),
                                   joiners=self.lockstep.joiners)
        self.ended = False  # "done" is out: processes that leave now end with the run
        self.deadline_s = cfg.sim.tick_deadline_s
        # (tick, wall time its wait for commands began) while world waits, else None:
        # one value, so the watchdog thread never pairs one tick with another's start
        self.collecting: tuple[int, float] | None = None
        self.stalled: set[str] = set()  # parked by the watchdog, not by a lost token
        self.world = self.lockstep.world
        self.live: set[str] = set()  # "role/robot" tokens alive now
        self.required_from: dict[str, int] = {}  # robot -> first tick its command is due
        self.cmds: dict[str, tuple[int, float, float]] = {}
        self.faults: dict[str, dict[str, str]] = {}  # law faults reported since collected
        # the commands taken in since the last ``cmds`` put, as they came, for the log,
        # and their bytes
        self.relayed: list[tuple[str, bytes]] = []
        self.relayed_bytes = 0
        #: the robots of the last ``poses`` and how long their ``poses`` can be
        self.poses_bound: tuple[tuple[str, ...], int] = ((), poses_bytes_max(()))
        self.cmd_keys: dict[str, CmdKey] = {}  # by the key a command came on: robots of the run
        self.tokens: dict[str, str] = {}  # robot -> its controller's token, "role/robot"
        keys = node.keys
        self.clock_pub = publisher(node.session, keys.clock)
        self.view_pub = publisher(node.session, keys.view)
        self.viewed = -VIEW_EVERY_S  # when the last view copy went (time.monotonic())
        self.unviewed: bytes | None = None  # the newest clock, if it has no copy yet
        self.poses_pub = publisher(node.session, keys.poses)
        self.cmds_pub = publisher(node.session, keys.cmds)
        self.state_pub = publisher(node.session, keys.state("world"))
        node.listen_hot(keys.cmd("*"))
        node.on_liveliness(keys.alive_all, lambda token, alive: node.wake(
            Local("live", (keys.leaf(token)[1:], alive))))
        self.config_text = ""
        #: robot -> the robots of its pool (one process, one session), if it is in one
        self.pool_of = {robot: pool for pool in pools for robot in pool}

        def on_spawn(query: zenoh.Query) -> None:
            node.wake(Local("spawn", query))

        def on_snapshot(query: zenoh.Query) -> None:
            node.wake(Local("snapshot", query))  # answered from the loop: a consistent tick

        node.queryable(keys.spawn(), on_spawn)
        node.queryable(keys.snapshot, on_snapshot)

    # -- what a late joiner fetches -----------------------------------------
    def _snapshot(self) -> bytes:
        w = self.world
        if not self.config_text:
            self.config_text = config_toml(self.cfg)
        return encode({"t": w.time, "tick": w.tick, "run": self.node.keys.run,
                       "config": self.config_text,
                       "poses": {r: list(p) for r, p in dict(w.poses).items()},
                       "slots": {r: [s.d, s.phi] for r, s in dict(w.slots).items()},
                       "parked": sorted(self.lockstep.parked), "live": sorted(self.live)})

    def _answer_spawn(self, query: zenoh.Query) -> None:
        try:
            self._reply_to_spawn(query)
        finally:
            query.drop()  # the query is over now, not when Python frees it

    def _reply_to_spawn(self, query: zenoh.Query) -> None:
        """A ``spawn/<robot>`` request: the robot is the key's (:mod:`admission`)."""
        robot = self.node.keys.leaf(str(query.key_expr))[-1]
        if not is_robot_id(robot):
            self.node.reject(Rejected("spawn", "key", f"not a robot id: {robot[:60]!r}"))
            query.reply(query.key_expr, encode({"ok": False, "reason": "bad request: the "
                                                "key's last chunk is no robot id"}))
            return
        if (busy := self.admission.too_often(robot)) is not None:
            self._refuse(query, robot, busy)
            return
        try:
            req = decode_spawn_request(query.payload.to_bytes() if query.payload else b"",
                                       robot)
        except Rejected as exc:
            self.node.reject(exc)
            query.reply(query.key_expr, encode({"ok": False, "reason": f"bad request: {exc}"}))
            return
        session = session_of(req.session)
        given_up = self.admission.joiners.given_up_reason(robot)
        refusal = self.admission.too_often(robot, session) or \
            self.admission.refusal(robot, session, req.mark) or (
                f"{robot} {given_up} in this run" if given_up is not None else None)
        if refusal is None and robot in self.world.slots and robot in self.lockstep.parked:
            # a restarted follower: its robot is still there; drive it again
            self.admission.admitted(robot, session, added=False, mark=req.mark)
            query.reply(query.key_expr, encode({"ok": True, "rejoin": True,
                                                "tick": self.world.tick + 1}))
            return
        refusal = refusal or self.lockstep.spawn_refusal(robot, req.start, Slot(req.d, req.phi)) \
            or self._link_refusal(robot)
        if refusal is not None:
            self._refuse(query, robot, refusal)
            return
        self.lockstep.spawn(robot, req.start, Slot(req.d, req.phi))
        self.admission.admitted(robot, session, mark=req.mark)
        self.required_from[robot] = self.world.tick + 1
        self._expect_announce(robot)
        query.reply(query.key_expr, encode({"ok": True, "rejoin": False,
                                            "tick": self.world.tick + 1}))

    def _refuse(self, query: zenoh.Query, robot: str, reason: str) -> None:
        """Answer a refusal; its event goes out unless one of the same robot key has
        just gone (:class:`~swarm.nodes.admission.Coalescer`)."""
        query.reply(query.key_expr, encode({"ok": False, "reason": reason}))
        self._refused_event(robot, reason, self.admission.events.offer(robot, reason))

    def _refused_event(self, robot: str, reason: str, offered: tuple[str, int] | None) -> None:
        if offered is None:
            return  # counted: the next event of this robot key stands for it too
        _source, count = offered  # "*": robots beyond the first MAX_KEYS, counted together
        body: dict[str, Any] = {"robot": robot, "reason": reason}
        if count > 1:
            body["repeated"] = count
        self._event("refused", body)

    def _link_refusal(self, robot: str) -> str | None:
        """Why ``robot`` may not join now, if the run's direct links are low-latency
        ones: with it, a tick's messages could be larger than they carry."""
        if not self.node.low_latency:
            return None
        return low_latency_refusal([*self.world.poses, *self.lockstep.ids_to_come(), robot])

    # -- inbox ---------------------------------------------------------------
    def _receive(self) -> str | None:
        """Handle one local wake-up or command; the robot whose command it was, if one."""
        item = self.node.recv()
        if isinstance(item, Local):
            if item.kind == "live":
                self._liveliness(*item.body)
            elif item.kind == "spawn":
                self._answer_spawn(item.body)
            elif item.kind == "deadline":
                self._stall(item.body)
            elif item.kind == "unannounced":
                self._unannounced(item.body)
            elif item.kind == "snapshot":
                try:
                    item.body.reply(item.body.key_expr, self._snapshot())
                finally:
                    item.body.drop()
            return None
        return self._take_command(item)

    def _take_command(self, item: Inbound) -> str | None:
        """Check one payload of ``cmd/<robot>`` and keep it; its robot, if taken."""
        key = item.key
        known = self.cmd_keys.get(key)
        if known is None:
            robot = self.node.keys.leaf(key)[1]
            if robot not in self.world.poses:
                return None  # a key of no robot of this run: nobody reads it
            known = self.cmd_keys[key] = CmdKey.of(robot, *self.world.limits(robot))
        robot, data = known.robot, item.data
        if robot not in self.world.poses:
            return None
        try:
            if len(data) > MAX_CMD_BYTES:
                raise Rejected(known.kind, "payload", f"{len(data)} bytes, over "
                               f"the {MAX_CMD_BYTES}-byte limit of a command")
            cmd = decode_cmd(data, robot, known.v_bound_mps, known.omega_bound_radps,
                             tick_window=(0, self.world.tick))
        except Rejected as exc:
            self.node.reject(exc)
            return None
        self.cmds[robot] = (cmd.tick, cmd.v_lin, cmd.omega)
        self.lockstep.count(known.kind)  # taken in: what the log gets from world
        self.relayed.append((robot, data))
        self.relayed_bytes += len(data) + known.relay_bytes
        if self.relayed_bytes > RELAY_BYTES or len(self.relayed) >= MAX_ROBOTS:
            self._relay()  # a flood before tick 0, or a tick of very many robots
        if cmd.law_fault is not None and robot != "leader":
            # parked by the lockstep for good; a stalled one (its law was slow) stays so
            self.faults.setdefault(robot, {"law": cmd.law_fault.law,
                                           "reason": cmd.law_fault.reason})
        elif robot in self.stalled and not self.ended:  # (one given up is not: _stall)
            self._unstall(robot)
        return robot

    def _liveliness(self, parts: list[str], alive: bool) -> None:
        if len(parts) != 2 or parts[0] not in ROLES or not parts[1]:
            self.node.reject(Rejected("alive", "key", f"not a role/robot token: "
                                      f"{'/'.join(parts)[:60]!r}"))
            return
        role, robot = parts
        if role in ("leader", "follower") and role != role_of(robot):
            # e.g. follower/leader: it would park (or drive) a robot of another role
            self.node.reject(Rejected("alive", "key", f"a {role} token for {robot!r}"))
            return
        token = f"{role}/{robot}"
        if alive:
            self.live.add(token)
            if role in ("leader", "follower"):
                # due from the first clock published after we saw the token
                self.required_from[robot] = max(self.required_from.get(robot, 0),
                                                self.world.tick + 1)
                if robot in self.lockstep.parked and robot not in self.admission.joiners.given_up:
                    self.lockstep.unpark(robot)
                    self._event("rejoin", {"robot": robot, "wall": time.time()})
            return
        if token not in self.live:
            return
        self.live.discard(token)
        if self.ended:
            return  # the run is over: a process that leaves now ends with it, no loss
        if role in ("leader", "follower"):
            for lost in self._gone_with(robot):
                if self.lockstep.park(lost) or lost in self.stalled:
                    self.stalled.discard(lost)
                    kind = "leader_lost" if lost == "leader" else "leave"
                    self._event(kind, {"robot": lost, "wall": time.time()})
        else:
            self._event("leave", {"token": token, "wall": time.time()})

    def _gone_with(self, robot: str) -> list[str]:
        """The robots whose controller went with ``robot``'s token: ``robot``, then the
        rest of its pool (:attr:`pool_of`). A pool's tokens all go with its session, but
        each comes to this loop on its own: on a loaded machine the second came a tick
        after the first, and the pool's robots were parked a tick apart. A pool mate's
        own token, when it comes, finds its robot parked already (no second event)."""
        return [robot, *(r for r in self.pool_of.get(robot, ()) if r != robot)]

    def _token(self, robot: str) -> str:
        """The liveliness token ``role/robot`` of ``robot``'s controller (made once)."""
        token = self.tokens.get(robot)
        if token is None:
            token = self.tokens[robot] = f"{role_of(robot)}/{robot}"
        return token

    def _required(self, robot: str, tick: int) -> bool:
        return self._token(robot) in self.live and self._driven(robot, tick)

    def _driven(self, robot: str, tick: int) -> bool:
        """Whether world drives ``robot`` at ``tick``: due from then, and not parked."""
        return self.required_from.get(robot, 0) <= tick and robot not in self.lockstep.parked

    def _event(self, kind: str, body: dict[str, Any]) -> None:
        self.lockstep.count(f"event/{kind}")
        self._put_once(self.node.keys.event(kind),
                       event_msg(self.world.time, self.world.tick, body))

    def _put_once(self, key: str, payload: bytes) -> None:
        """A put on a key without a publisher of its own, as the lockstep's are put:
        express, blocking on congestion."""
        self.node.session.put(key, payload, express=True,
                              congestion_control=zenoh.CongestionControl.BLOCK)

    # -- lockstep (the tick sequence is the model's: run_lockstep) ----------
    def run(self) -> None:
        timer = self.node.stop_after(
            STARTUP_TIMEOUT_S, f"timed out after {STARTUP_TIMEOUT_S:.0f} s waiting for "
            + ", ".join(self.expect))
        while not all(tok in self.live for tok in self.expect):
            self._receive()
        timer.cancel()
        self.required_from = {r: 0 for r in self.required_from}
        self.pace.restart(self.world.time)  # a fork's first tick is its start
        threading.Thread(target=self._watch_deadline, name="deadline", daemon=True).start()
        try:
            run_lockstep(self.lockstep, self)
        finally:  # stopped or not: the commands it took in go to the log
            with contextlib.suppress(zenoh.ZError):
                self._relay()
        self.ended = True
        self._drain()

    def _drain(self) -> None:
        """After ``done``: relay the answers to the final clock as they come, until the
        controllers have left and every answer due is in (:data:`DRAIN_S` at most), then
        world's last ``cmds``. The controllers see ``lockstep/end`` and leave before
        world's own token goes, so none of them mistakes the end of the run for a lost
        world."""
        final = self.world.tick
        owed = self._owed_at_end(final)
        self.node.stop_after(DRAIN_S, "drained", ok=True)
        try:
            while owed or any(tok.split("/")[0] in ("leader", "follower")
                              for tok in self.live):
                robot = self._receive()
                if robot is not None:
                    if self.cmds[robot][0] == final:
                        owed.discard(robot)
                    self._relay()
        except NodeStopped:
            pass
        for item in self.node.pending_hot():  # what is in, read or not
            if (robot := self._take_command(item)) is not None and self.cmds[robot][0] == final:
                owed.discard(robot)
        self._relay(last=True)
        self._await_the_recorder()
        if owed:  # the log's last cmds lacks them (their controllers died, or worse)
            print(f"swarm node world: no answer to the final clock (tick {final}) from "
                  f"{', '.join(sorted(owed))} within {DRAIN_S:.0f} s", file=sys.stderr,
                  flush=True)

    def _await_the_recorder(self) -> None:
        """After world's last ``cmds``, stay until the recorder has left (it leaves once
        it has logged that ``cmds``), within what is left of :data:`DRAIN_S`: world's
        token gone can reach the recorder before world's last messages do (by the
        router, declarations first), and a recorder that has everything else ends on a
        quiet bus 0.3 s later (recorder.QUIET_S), without them. Inferred, not seen: a
        pooled run's final ``cmds`` record lacked half its robots (the leader among
        them) while world named none as missing. A drain that ran out of time waits for
        nothing more."""
        try:
            while any(tok.startswith("recorder/") for tok in self.live):
                self._receive()
        except NodeStopped:
            pass

    def event(self, kind: str, body: dict[str, Any]) -> None:
        if kind == "done":
            for robot, reason, count in self.admission.events.flush():  # held back
                self._refused_event(robot, reason, (robot, count))
            body["counts"] = self.lockstep.done_counts()  # those refusals counted too
        if kind == "done" and self.outcome:
            write_json_atomic(Path(self.outcome), body)  # before anyone hears of it
        if kind == "join" and self._token(body["robot"]) not in self.live:
            # a join of the config whose process is gone by its tick (or a hand join
            # not announced yet): parked after the deadline, not left undriven
            self._expect_announce(body["robot"])
        self._event(kind, body)
        if kind == "done":  # the view's final clock; the controllers' end (small: it
            self._copy_to_view()  # may cross low-latency links)
            self._put_once(self.node.keys.end, end_msg(self.world.time, self.world.tick))

    def publish(self, lockstep: Lockstep) -> None:
        """The clock first (the controllers wait for it), its copy on ``lockstep/view``
        if :data:`VIEW_EVERY_S` has passed, then one ``poses`` message (every robot's
        pose and note of the tick, for the recorder) with the commands taken in since
        the last relay (:meth:`_riding_relay`); if they do not fit there, on ``cmds``
        after it (:meth:`_relay`)."""
        w = self.world
        t = w.time
        clock = clock_msg(w.tick, t, w.poses)
        self.clock_pub.put(clock)
        lockstep.count("clock")
        self.unviewed = clock
        if (now := time.monotonic()) - self.viewed >= VIEW_EVERY_S:
            self._copy_to_view()
            self.viewed = now
        self.poses_pub.put(poses_msg(w.tick, t, w.poses, lockstep.notes, self._riding_relay()))
        lockstep.count("poses")
        self.node.sim_t = t
        self._relay()

    def _riding_relay(self) -> list[tuple[str, bytes]]:
        """The commands taken in since the last relay, taken off to ride in this tick's
        ``poses``, if ``poses`` with them is sure to be at most POSES_RELAY_MAX bytes
        (:func:`~swarm.bus.codec.poses_bytes_max`, kept for the robots of the run); else
        none (they go on ``cmds``)."""
        ids = tuple(self.world.poses)
        if ids != self.poses_bound[0]:
            self.poses_bound = (ids, poses_bytes_max(ids))
        riding = self.relayed
        if not riding or not relay_rides(self.poses_bound[1], self.relayed_bytes):
            return []
        self.relayed, self.relayed_bytes = [], 0
        return riding

    def _copy_to_view(self) -> None:
        """The newest clock to ``lockstep/view``, unless it went there already."""
        if self.unviewed is not None:
            self.view_pub.put(self.unviewed)
            self.unviewed = None

    def _relay(self, last: bool = False) -> None:
        """Put the commands taken in since the last relay (if any, or if ``last``)
        on ``cmds``, as they came, at most :data:`RELAY_BYTES` of them a message: the
        recorder logs them as the ``cmd/<robot>`` messages they were. A command world
        refused is not among them (it is counted as refused). ``last``: the run's
        last, which ends the recorder's log."""
        tick, t = self.world.tick, self.world.time
        batches = relay_batches(self.relayed) or ([[]] if last else [])
        self.relayed, self.relayed_bytes = [], 0
        for k, batch in enumerate(batches):
            self.cmds_pub.put(cmds_msg(tick, t, batch, last and k == len(batches) - 1))

    def collect(self, tick: int) -> dict[str, tuple[float, float]]:
        return self._collect_commands(tick)

    def snapshot(self, lockstep: Lockstep) -> None:
        """World's snapshot of the tick beginning now, in parts on ``state/world`` (each
        small enough for a low-latency link), before anything else of the tick."""
        parts = state_msgs(lockstep.tick, self.world.time, lockstep.snapshot())
        for data in parts:
            self.state_pub.put(data)
        lockstep.count("state/world", len(parts))

    def law_faults(self) -> dict[str, dict[str, str]]:
        faults, self.faults = self.faults, {}
        return faults

    def after_step(self, lockstep: Lockstep) -> None:
        self.pace(self.world.time)

    def _owed_at_end(self, final: int) -> set[str]:
        """The robots whose answer to the final clock is due and not in yet, their
        tokens there or not: a controller that answered and left at once (a pool, quick)
        can be gone before world drains, its token's end in before its commands (by the
        router, they by the direct link); a robot world had parked owes nothing."""
        return {r for r in self.world.poses
                if self._driven(r, final) and self.cmds.get(r, (-1,))[0] != final}

    def _unanswered(self, tick: int) -> set[str]:
        """The robots whose command of ``tick`` is due and not in yet."""
        return {r for r in self.world.poses
                if self._required(r, tick) and self.cmds.get(r, (-1,))[0] != tick}

    def _collect_commands(self, tick: int) -> dict[str, tuple[float, float]]:
        waiting = self._unanswered(tick)
        self.collecting = (tick, time.monotonic())
        while waiting:
            robot = self._receive()
            if robot is None:  # who is required may have changed
                waiting = self._unanswered(tick)
            elif self.cmds[robot][0] == tick:
                waiting.discard(robot)
        self.collecting = None
        return {r: (c[1], c[2]) for r, c in self.cmds.items()
                if c[0] == tick and r in self.world.poses}

    # -- the watchdog --------------------------------------------------------
    def _watch_deadline(self) -> None:
        """A thread: wake the loop once a tick has waited longer than the deadline."""
        fired = -1
        while not self.ended:
            time.sleep(self.deadline_s / 4)
            waiting = self.collecting
            if waiting is not None and waiting[0] != fired and \
                    time.monotonic() - waiting[1] > self.deadline_s:
                fired = waiting[0]
                self.node.wake(Local("deadline", waiting[0]))

    def _stall(self, tick: int) -> None:
        """The deadline of ``tick`` passed: every controller still owing its command is
        declared stalled and its robot parked (it rejoins when it answers again)."""
        waiting = self.collecting
        if waiting is None or waiting[0] != tick:
            return  # a wake-up for a tick already done
        waited = time.monotonic() - waiting[1]
        if waited < self.deadline_s:
            return
        for robot in sorted(self.world.poses):
            if not self._required(robot, tick) or self.cmds.get(robot, (-1,))[0] == tick:
                continue
            if self.admission.joiners.stalled(robot):  # a joiner's, too often: for good, apart
                if self.lockstep.park_joiner(robot):  # (driven till now: not among stalled)
                    self._event("leave", {"robot": robot,
                                          "reason": self.admission.joiners.given_up_reason(robot),
                                          "waited_s": waited, "wall": time.time()})
                continue
            if self.lockstep.park(robot):
                self.stalled.add(robot)
                law = {} if robot == "leader" else {"law": self.lockstep.scenario.law_of(
                    robot).name}
                self._event("stalled", {"robot": robot, "waited_s": waited,
                                        "deadline_s": self.deadline_s, **law,
                                        "wall": time.time()})

    def _expect_announce(self, robot: str) -> None:
        """A joiner world said yes to announces itself next (its token); one whose token
        has not come within ``sim.tick_deadline_s`` (the reply lost, the joiner gone)
        is parked, so that its robot is not left undriven and a ``swarm join --id`` can
        drive it again."""
        timer = threading.Timer(self.deadline_s, self.node.wake,
                                args=(Local("unannounced", robot),))
        timer.daemon = True
        timer.start()

    def _unannounced(self, robot: str) -> None:
        if self.ended or self._token(robot) in self.live:
            return
        if robot not in self.world.poses:
            self._expect_announce(robot)  # not in the world yet: no tick since; wait on
            return
        joiner = robot in self.admission.joiners.added  # not a robot of the config
        if self.lockstep.park_joiner(robot) if joiner else self.lockstep.park(robot):
            if joiner:  # its session may add another, its identity be handed out again
                self.admission.free(robot)
            self._event("leave", {"robot": robot, "reason": "never announced itself",
                                  "wall": time.time()})

    def _unstall(self, robot: str) -> None:
        """A stalled controller answered again: drive its robot from the next tick."""
        self.stalled.discard(robot)
        self.lockstep.unpark(robot)
        self.required_from[robot] = self.world.tick + 1
        self._event("rejoin", {"robot": robot, "after": "stalled", "wall": time.time()})


def run_world(node: Node, cfg: Config, rate: float | None, expect: list[str],
              seed: int, hold_open_s: float = 0.0, outcome: str | None = None,
              issued: str | None = None, restore: str | None = None,
              pools: tuple[tuple[str, ...], ...] = ()) -> None:
    """Run world until the run is over (``outcome``, ``issued``, ``restore``, ``pools``:
    see NodeOptions)."""
    restored = None if restore is None else restored_lockstep(cfg, seed, hold_open_s, restore)
    node.announce()
    WorldNode(node, cfg, rate, expect, seed, hold_open_s, outcome, issued, restored,
              pools).run()
