"""``swarm up CONFIG``: the distributed run.

Embeds a Zenoh router in this process (or connects to ``--connect``), starts
world, planner, leader, one process per follower (or per pool of
``--robots-per-process`` followers, :mod:`swarm.runner.pools`) and the recorder as
separate OS processes (:mod:`swarm.runner.supervisor`), shows a live view, ends them all on
finish or Ctrl-C, and writes ``result.json`` beside ``run.mcap``.

The outcome is world's: the launcher reads ``event/done`` only from world's
report, and judges a process that exits by its exit code. A node exits 0 only
when the run is done or it was asked to stop, so an exit 0 is no loss (world's
``leave`` event says when a robot was lost); any other exit code before the
run's end is logged as ``process_exit``.
"""

from __future__ import annotations

import json
import os
import queue
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh
from rich.console import Console
from rich.live import Live

from swarm.bus.keys import Keys
from swarm.bus.messages import (
    Rejected,
    decode_clock,
    decode_event,
    decode_rejected,
    is_robot_id,
)
from swarm.bus.session import (
    low_latency_refusal,
)
from swarm.config import ConfigError, config_toml
from swarm.files import make_run_folder, write_json_atomic, write_text_atomic
from swarm.nodes.base import STARTUP_TIMEOUT_S
from swarm.nodes.reports import LatestReports
from swarm.process import deadline, interrupt_on_sigterm
from swarm.runner.finish import finish_run
from swarm.runner.inbox import Inbox
from swarm.runner.liveview import LiveView
from swarm.runner.options import UpOptions
from swarm.runner.outputs import RunContext, recorder_exit
from swarm.runner.pools import plan_pools
from swarm.runner.router import open_router, router_error
from swarm.runner.sessions import SESSIONS_PER_IDENTITY, SessionWatch
from swarm.runner.stacks import launcher_stacks_to
from swarm.runner.supervisor import (
    EXIT_GRACE_S,
    OUTCOME_FILE,
    PLANNER,
    RECORDER,
    RECORDER_WAIT_FACTOR,
    Child,
    Fork,
    Swarm,
)

#: Restarts a child may get under --restart on-failure.
MAX_RESTARTS = 3
#: Children that are never restarted: world owns the truth; a new recorder would
#: start a new file; a viewer that failed (its port taken) would fail again.
NOT_RESTARTED = ("world", "recorder", "viewer")
#: How long closing the router may take before the launcher exits anyway (s).
CLOSE_DEADLINE_S = 3.0
#: How often the live view is redrawn (s).
REDRAW_S = 0.25
#: How often the launcher looks for children that ended (s). Each look polls every
#: child; after every message it cost the launcher more CPU than anything else it
#: did (0.69 against 0.42 ms a tick at 16 followers, docs/benchmarks.md).
JUDGE_S = 0.1
#: World's events that say a process may have ended, and how the launcher looks then:
#: every EAGER_S for EAGER_FOR_S (a child's exit status comes through the forkserver,
#: which may tell it after world's event has come).
GONE_KINDS = ("leave", "leader_lost")
EAGER_S, EAGER_FOR_S = 0.01, 0.5
#: The most messages the launcher handles between two looks at its children.
DRAIN_MAX = 1000
#: An event larger than this is no event of world's (bytes; ``done`` aside, whose
#: outcome the launcher reads from world's file): refused and counted.
EVENT_MAX_BYTES = 16 * 1024
#: Events of one kind from one source kept for result.json; the rest are counted
#: (a "coalesced" event names each such source once). At most MAX_EVENT_SOURCES
#: (kind, source) pairs are told apart; the others count together as ("*", "*").
EVENTS_PER_SOURCE = 100
MAX_EVENT_SOURCES = 1024
#: World writes the run's outcome before it announces ``done``, and ends after it: the
#: launcher ends the run on either. A ``done`` that has not come DONE_LATE_S after the
#: outcome is there, from a world still up, is not waited for any longer (s): the run is
#: over (a world stuck after it, a ``done`` lost on a congested bus, would otherwise
#: have kept the launcher waiting without end).
DONE_LATE_S = 10.0


class WorldExited(Exception):
    """World ended before it reported the end of the run."""


def remove_made_folders(out_dir: Path, first_made: Path) -> None:
    """Remove ``out_dir`` and the folders above it up to ``first_made``, those this run
    made, each only if empty (another run may have made one of them its own since)."""
    shutil.rmtree(out_dir, ignore_errors=True)
    if out_dir == first_made:
        return
    for folder in out_dir.parents:
        try:
            folder.rmdir()
        except OSError:
            return  # not empty: someone else's now
        if folder == first_made:
            return


def read_newest_clock(ring: Any, view: LiveView, rejects: dict[str, int],
                      key: str = "lockstep/view") -> None:
    """Show the clock waiting in ``ring`` (a subscriber's ring channel of ``key``), if
    any; a clock that fails its checks is counted in ``rejects`` under ``key`` and not
    shown. Clocks the ring overwrote were never read, so never used: nothing to count."""
    sample = ring.try_recv()
    if sample is None:
        return
    try:
        view.on_clock(decode_clock(sample.payload.to_bytes()))
    except Rejected:
        rejects[key] = rejects.get(key, 0) + 1


@dataclass
class Launcher:
    """The launcher's side of one distributed run: its inbox, view and children."""

    ctx: RunContext
    opts: UpOptions
    swarm: Swarm
    view: LiveView
    inbox: Inbox = field(default_factory=Inbox)
    #: the newest rejected/<node> report of each node, decoded as the view is drawn
    reports: LatestReports = field(default_factory=LatestReports)
    #: world's ``lockstep/view`` (a clock now and then) as a ring of one: the newest,
    #: read when the view is drawn (a clock a tick through a Python callback was most
    #: of the launcher's work; a clock a tick through the router cost the lockstep).
    clock: Any = None
    #: a --secure run's sessions per identity (swarm.run.sessions), else None
    sessions: SessionWatch | None = None
    events: list[dict[str, Any]] = field(default_factory=list)
    restarts: dict[str, int] = field(default_factory=dict)
    judged: set[tuple[str, int]] = field(default_factory=set)
    looked_at: float = 0.0  # when the launcher last looked for children that ended
    eager_until: float = 0.0  # until when it looks every EAGER_S (a token went)
    outcome_seen: float | None = None  # when world's outcome file was first seen
    done: dict[str, Any] | None = None
    done_wall: float | None = None
    own_rejects: dict[str, int] = field(default_factory=dict)
    rejected: dict[str, dict[str, int]] = field(default_factory=dict)
    #: (kind, source) -> events of it taken so far; those beyond EVENTS_PER_SOURCE are
    #: counted here only, and named once in result.json (a "coalesced" event)
    event_counts: dict[tuple[str, str], int] = field(default_factory=dict)

    @property
    def outcome_path(self) -> Path:
        """Where world writes the run's outcome before it announces ``done``."""
        return self.ctx.out_dir / OUTCOME_FILE

    def on_sample(self, sample: zenoh.Sample) -> None:
        """zenoh's callback for events: queue the raw payload (never block or decode here)."""
        self.inbox.put(str(sample.key_expr), sample.payload.to_bytes())

    def on_report(self, sample: zenoh.Sample) -> None:
        """zenoh's callback for ``rejected/<node>``: keep the newest of each node."""
        key = str(sample.key_expr)
        node = key.rsplit("/", 1)[-1]
        if not self.reports.put(node, key, sample.payload.to_bytes()):
            self.count_own(f"rejected/{node}" if is_robot_id(node) else "rejected")

    def count_own(self, key: str) -> None:
        """A payload the launcher itself refused (or dropped), under ``key``."""
        self.own_rejects[key] = self.own_rejects.get(key, 0) + 1

    def read_reports(self, everything: bool = False) -> None:
        """Decode the newest report of each node that came since the last read."""
        for key, data in self.reports.take_all() if everything else self.reports.take_due():
            self.handle(key, data)

    def read_clock(self) -> None:
        """Update the view from world's newest clock, if one came since the last read."""
        if self.clock is not None:
            read_newest_clock(self.clock, self.view, self.own_rejects)

    def handle(self, key: str, data: bytes) -> None:
        """One payload of the run's events or rejection reports."""
        parts = Keys(self.ctx.run_id).leaf(key)
        try:
            if parts[0] == "rejected" and len(parts) == 2:
                report = decode_rejected(data, parts[1])
                self.rejected[report.node] = dict(report.totals)
            elif parts[0] == "event" and len(parts) == 2 and self.done is None:
                if parts[1] != "done" and len(data) > EVENT_MAX_BYTES:
                    raise Rejected(f"event/{parts[1]}" if is_robot_id(parts[1]) else "event",
                                   "payload", f"{len(data)} bytes, over the "
                                   f"{EVENT_MAX_BYTES}-byte limit of an event")
                self.on_event(parts[1], data)
        except Rejected as exc:
            self.count_own(exc.key)

    def on_event(self, kind: str, data: bytes) -> None:
        """An event of world; ``done`` only says that world's outcome may be written."""
        event = decode_event(data, kind)
        if kind == "done":
            self.take_outcome()
            return
        # the key names the kind: a body's own "kind" (anyone's, on an open bus) does not
        body = {"kind": kind, "t": event.t, "tick": event.tick,
                **{k: v for k, v in event.body.items() if k != "kind"}}
        if not self.keep_event(kind, body):
            return
        self.events.append(body)
        if kind in GONE_KINDS:
            self.eager_until = time.monotonic() + EAGER_FOR_S
        try:
            self.view.on_event(kind, body)
        except (KeyError, TypeError, ValueError):  # a plain body of another shape
            self.own_rejects[f"event/{kind}"] = self.own_rejects.get(f"event/{kind}", 0) + 1

    def keep_event(self, kind: str, body: dict[str, Any]) -> bool:
        """Whether to keep an event for result.json: at most EVENTS_PER_SOURCE of one
        kind from one source (its robot, or the first robot of a collision); the rest
        are counted, and named once at the end (:meth:`coalesced`)."""
        source = body.get("robot", body.get("a", ""))
        pair = (kind, source if isinstance(source, str) else "")
        if pair not in self.event_counts and len(self.event_counts) >= MAX_EVENT_SOURCES:
            pair = ("*", "*")
        self.event_counts[pair] = self.event_counts.get(pair, 0) + 1
        return self.event_counts[pair] <= EVENTS_PER_SOURCE

    def coalesced(self) -> list[dict[str, Any]]:
        """One event per (kind, source) that had more than EVENTS_PER_SOURCE: how many
        of it were not kept."""
        return [{"kind": "coalesced", "event": kind, "source": source,
                 "count": n - EVENTS_PER_SOURCE, "t": self.view.t}
                for (kind, source), n in self.event_counts.items() if n > EVENTS_PER_SOURCE]

    def take_outcome(self) -> None:
        """The run's outcome as world wrote it (nothing yet if it has not: a ``done``
        on the bus from anyone else is no outcome)."""
        try:
            self.done = json.loads(self.outcome_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return
        self.done_wall = time.monotonic()

    def take_late_outcome(self, now: float) -> None:
        """The outcome from world's file once ``done`` is DONE_LATE_S late (``now``:
        time.monotonic()); a notice says so."""
        if self.done is not None or not self.outcome_path.exists():
            return
        if self.outcome_seen is None:
            self.outcome_seen = now
        elif now - self.outcome_seen >= DONE_LATE_S:
            self.drain(0.0)  # world's last events first (its done, if it has just come)
            if self.done is not None:
                return
            self.take_outcome()
            if self.done is not None:
                self.done_wall = self.outcome_seen  # the run's end, for its pace
                self.view.notice(f"world's done had not come {DONE_LATE_S:.0f} s after "
                                 "its outcome: the run is over")

    def read_final_counts(self) -> None:
        """Each node's final count of refused payloads, from the file it wrote as it
        ended (what it reported on the bus may still be under way)."""
        for path in sorted((self.ctx.out_dir / "logs").glob("*.rejected.json")):
            name = path.name.removesuffix(".rejected.json")
            try:
                totals = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            if totals:
                self.rejected[name] = {str(k): int(v) for k, v in totals.items()}

    def draw(self, live: Live) -> None:
        """Redraw the view."""
        self.read_clock()
        self.read_reports()
        self.note_session_floods()
        mine = {*self.swarm.pids, *self.view.world.poses}  # the run's processes, so far
        self.view.rejected = sum(sum(t.values()) for n, t in self.rejected.items()
                                 if n in mine) + sum(self.own_rejects.values())
        live.update(self.view.render())

    def note_session_floods(self) -> None:
        """An identity that holds more sessions than SESSIONS_PER_IDENTITY: one
        ``session_flood`` event names it (its ``sessions``: the most it held, kept up to
        date), and a notice. Only named: zenoh gives no way to close them."""
        if self.sessions is None:
            return
        for name in self.sessions.newly_over():
            self.events.append({"kind": "session_flood", "identity": name,
                                "limit": SESSIONS_PER_IDENTITY, "t": self.view.t,
                                "wall": time.time()})
            self.view.notice(f"t = {self.view.t:6.2f} s  identity {name} holds more than "
                             f"{SESSIONS_PER_IDENTITY} sessions")
        for event in self.events:
            if event["kind"] == "session_flood":
                event["sessions"] = self.sessions.peak.get(event["identity"], 0)

    def drain(self, timeout_s: float) -> None:
        """Handle the messages queued now, at most DRAIN_MAX of them (waiting up to
        ``timeout_s`` for the first): a flood on the bus cannot keep the launcher
        from looking at its children and redrawing."""
        try:
            self.handle(*self.inbox.get(timeout_s))
            for _ in range(DRAIN_MAX):
                self.handle(*self.inbox.get())
        except queue.Empty:
            return

    def run_rejections(self) -> tuple[dict[str, dict[str, int]], list[str]]:
        """The refusals counted by processes of the run (its children, the launcher, and
        the robots of world's outcome but the joiners that never announced themselves),
        and the names of the other nodes that reported on ``rejected/*`` (each once):
        their numbers are theirs to say, not the run's."""
        self.read_reports(everything=True)
        done = self.done or {}
        ours = {*self.swarm.pids, *done.get("poses", {})} - set(done.get("parked_joiners", []))
        if self.inbox.dropped:
            self.own_rejects["inbox"] = self.inbox.dropped
        if self.reports.dropped:
            self.own_rejects["rejected"] = self.own_rejects.get("rejected", 0) + \
                self.reports.dropped
        rejected = {n: t for n, t in self.rejected.items() if n in ours}
        if self.own_rejects:
            rejected["launcher"] = dict(self.own_rejects)
        return rejected, sorted(set(self.rejected) - ours)

    def judge_exits(self) -> None:
        """Log and act on children that ended before the run did."""
        for child in self.swarm.exited():
            if (child.name, child.proc.pid) in self.judged:
                continue
            self.drain(0.0)  # what it said before it went is in the queue: read it first
            if child.name == "world" and self.done is None:
                self.take_outcome()
            if self.done is not None:
                return  # the run is over: whoever ends now ends with it
            self.judged.add((child.name, child.proc.pid))
            self.read_clock()  # the sim time of its notice
            code = child.proc.returncode
            if child.name == "world":
                raise WorldExited(f"world exited ({code}) before the run ended; "
                                  f"see {child.log}")
            if code == 0:
                continue  # asked to stop: no loss of its own (world reports the robot)
            self.events.append({"kind": "process_exit", "process": child.name,
                                "exit_code": code, "t": self.view.t, "wall": time.time(),
                                "log": str(child.log)})
            self.view.notice(f"t = {self.view.t:6.2f} s  process {child.name} exited ({code})")
            self.maybe_restart(child)

    def maybe_restart(self, child: Child) -> None:
        """Under ``--restart on-failure``: start a failed controller or planner again."""
        if not self.opts.restart or child.name in NOT_RESTARTED or \
                self.restarts.get(child.name, 0) >= MAX_RESTARTS:
            return
        self.restarts[child.name] = self.restarts.get(child.name, 0) + 1
        new = self.swarm.respawn(child.name)
        self.events.append({"kind": "restart", "process": child.name, "pid": new.proc.pid,
                            "t": self.view.t, "wall": time.time()})
        self.view.notice(f"t = {self.view.t:6.2f} s  restarted {child.name}")
        self.write_pids()

    def write_pids(self) -> None:
        write_json_atomic(self.ctx.out_dir / "pids.json",
                          {"launcher": os.getpid(), **self.swarm.pids})

    def next_look(self) -> float:
        """When the launcher looks for ended children next (time.monotonic())."""
        eager = time.monotonic() < self.eager_until
        return self.looked_at + (EAGER_S if eager else JUDGE_S)

    def pump(self, console: Console) -> dict[str, Any]:
        """Run until world reports the end; world's ``done`` payload."""
        with Live(self.view.render(), console=console, refresh_per_second=4,
                  transient=True) as live:
            last = 0.0
            while self.done is None:
                self.drain(max(0.0, self.next_look() - time.monotonic()))
                if self.done is None and time.monotonic() >= self.next_look():
                    self.judge_exits()
                    self.take_late_outcome(time.monotonic())
                    self.looked_at = time.monotonic()
                if time.monotonic() - last > REDRAW_S:
                    self.draw(live)
                    last = time.monotonic()
        return self.done


def up_distributed(ctx: RunContext, opts: UpOptions, console: Console) -> int:
    """Run the scenario as a swarm of processes; the exit code."""
    interrupt_on_sigterm()
    made = next((d for d in reversed([ctx.out_dir, *ctx.out_dir.parents]) if not d.exists()),
                None)  # the first folder this run makes, if it makes any
    make_run_folder(ctx.out_dir)
    for stale in [ctx.out_dir / OUTCOME_FILE, *(ctx.out_dir / "logs").glob("*.rejected.json")]:
        stale.unlink(missing_ok=True)  # an earlier run's (--force): never this one's
    controllers, fork = run_controllers(ctx)
    pools = plan_pools([r for r in controllers[1:] if r not in opts.external],
                       opts.robots_per_process, controllers)
    try:
        bus = open_router(opts, ctx, pools)
    except zenoh.ZError as exc:
        if made is not None:  # a bus that cannot open leaves no run folder behind
            remove_made_folders(ctx.out_dir, made)
        raise ConfigError(router_error(opts, exc)) from None
    session, endpoint, secrets = bus.session, bus.endpoint, bus.secrets
    launcher_stacks_to(ctx.out_dir / "logs")  # kill -USR1: where it is (swarm.runner.stacks)
    keys = Keys(ctx.run_id)
    effective = ctx.out_dir / "config.toml"
    write_text_atomic(effective, config_toml(ctx.cfg))
    write_json_atomic(ctx.out_dir / "run.json", {"run_id": ctx.run_id, "endpoint": endpoint,
                                                 "local_endpoint": bus.local,
                                                 "world_link": bus.world_link,
                                                 "launcher": os.getpid(),
                                                 "secure": secrets is not None})
    swarm = Swarm(ctx.run_id, bus.local, effective.resolve(), ctx.out_dir, ctx.seed, opts.rate,
                  opts.hold_open_s, secrets=secrets, world_link=bus.world_link,
                  low_latency=bus.world_link is not None and
                  low_latency_refusal(controllers) is None,
                  parsed=ctx.cfg)  # what config.toml reads back as (tests/unit/test_config_errors)
    launcher = Launcher(ctx, opts, swarm, LiveView(ctx.cfg.name, ctx.scenario, ctx.run_id,
                                                           ctx.cfg.preset))
    subs: list[Any] = [session.declare_subscriber(keys.event("*"), launcher.on_sample),
                       session.declare_subscriber(keys.rejected("*"), launcher.on_report)]
    launcher.clock = session.declare_subscriber(keys.view, zenoh.handlers.RingChannel(1))
    subs.append(launcher.clock)
    if secrets is not None:
        launcher.sessions = SessionWatch(session)
        subs.append(launcher.sessions)
    wall0 = time.monotonic()
    code = 1
    try:
        swarm.start_all(controllers, opts.record, opts.foxglove, opts.external, pools,
                        fork)
        if opts.foxglove is not None:
            console.print(f"swarm: Foxglove: open ws://{opts.foxglove[0]}:{opts.foxglove[1]}")
        for robot in opts.external:
            console.print(external_notice(ctx, endpoint, keys, robot, secrets), markup=False,
                          highlight=False, soft_wrap=True)
        launcher.write_pids()
        done = launcher.pump(console)
        swarm.wait_all(EXIT_GRACE_S, besides=(RECORDER, PLANNER))
        wait_for_the_log(swarm, launcher, time.monotonic() - wall0, ctx.out_dir / "run.mcap")
        swarm.wait_all(EXIT_GRACE_S)  # the planner: world's done reaches it after the log's
        launcher.read_final_counts()
        launcher.note_session_floods()
        code = finish_run(ctx, done, time.monotonic() - wall0,
                          launcher.events + launcher.coalesced(),
                          _extra(ctx, opts, endpoint, launcher, wall0), console)
    except WorldExited as exc:
        console.print(f"[red]swarm: {exc}[/]")
        code = 1
    except KeyboardInterrupt:
        console.print("swarm: interrupted; stopping every process")
        code = 130
    finally:
        swarm.stop_all()
        with deadline(CLOSE_DEADLINE_S, code, "closing the router"):
            for s in subs:
                s.close() if isinstance(s, SessionWatch) else s.undeclare()
            bus.close()
    return code


def wait_for_the_log(swarm: Swarm, launcher: Launcher, run_wall_s: float, log: Path) -> None:
    """Give a recorder still logging after the run (niced, it can be behind on a busy
    machine) as long again as the run took (EXIT_GRACE_S at least), and on while its
    log grows (:meth:`Swarm.wait_recorder`: LOG_STALL_S without growing, or
    RECORDER_WAIT_FACTOR times that in all); one stopped still at it is named
    (a ``recorder_stopped`` event: ``result.json``'s ``mcap_complete`` is false)."""
    start = time.monotonic()
    floor_s = max(EXIT_GRACE_S, run_wall_s)
    if not swarm.wait_recorder(log, floor_s, RECORDER_WAIT_FACTOR * floor_s):
        launcher.events.append({"kind": "recorder_stopped", "t": launcher.view.t,
                                "wall": time.time(),
                                "waited_s": time.monotonic() - start})


def run_controllers(ctx: RunContext) -> tuple[list[str], Fork | None]:
    """The controllers the launcher starts (the leader, the followers, the scheduled
    joins; a fork's: those its snapshot restores, ``swarm.runner.fork``) and, for a fork,
    what they and world start from (their files, written now)."""
    sc = ctx.scenario
    if ctx.fork is None:
        return ["leader", *sc.follower_ids, *sc.scheduled_join_ids], None
    from swarm.runner.fork import fork_controllers, write_restore_files
    controllers = fork_controllers(sc, ctx.fork.snapshot)
    return controllers, write_restore_files(ctx.fork, ctx.out_dir, controllers,
                                            history=bool(sc.metric_plugins))


def external_notice(ctx: RunContext, endpoint: str, keys: Keys, robot: str,
                    secrets: Path | None) -> str:
    """What the user of ``--external ROBOT`` needs to drive it (docs/protocol.md)."""
    how = f" with the zenoh config {secrets / f'{robot}.json5'}" if secrets else ""
    return (f"swarm: {robot} is yours to drive: connect to {endpoint}{how} (run "
            f"{ctx.run_id}, {ctx.out_dir / 'run.json'}), subscribe {keys.clock} and "
            f"{keys.end}, declare the token {keys.alive('follower', robot)}, put "
            f"{keys.cmd(robot)} each tick (docs/protocol.md; e.g. python "
            f"examples/foreign_follower.py {ctx.out_dir} {robot}); world waits "
            f"{STARTUP_TIMEOUT_S:.0f} s for it")


def _extra(ctx: RunContext, opts: UpOptions, endpoint: str, launcher: Launcher,
           wall0: float) -> dict[str, Any]:
    """What only a distributed run's ``result.json`` has: endpoint, pace, start-up."""
    done, view = launcher.done or {}, launcher.view
    wall = time.monotonic() - wall0
    first = view.first_tick_wall or wall0
    lockstep_s = max((launcher.done_wall or time.monotonic()) - first, 1e-9)
    rejected, unknown = launcher.run_rejections()
    return {"endpoint": endpoint, "rate": "max" if opts.rate is None else opts.rate,
            "rejected": rejected,
            "rejected_total": sum(sum(t.values()) for t in rejected.values()),
            "unknown_reporters": unknown,
            "mcap": "run.mcap" if opts.record else None,
            "mcap_complete": None if not opts.record else recorder_exit(launcher.events) is None,
            "real_time_factor": float(done.get("sim_time_s", 0.0)) / wall,
            "startup_s": first - wall0,
            "lockstep_ticks_per_s": int(done.get("ticks", 0)) / lockstep_s}
