"""``swarm up CONFIG``: the distributed run.

Embeds a Zenoh router in this process (or connects to ``--connect``), starts
world, planner, leader, one process per follower and the recorder as separate
OS processes, shows a live view, ends them all on finish or Ctrl-C, and writes
``result.json`` beside ``run.mcap``.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import multiprocessing.context
import multiprocessing.process
import os
import queue
import secrets
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh
from rich.console import Console, Group
from rich.live import Live
from rich.table import Table
from rich.text import Text

from swarm.bus.codec import CodecError, decode
from swarm.bus.keys import Keys
from swarm.bus.session import free_tcp_port, open_session
from swarm.config import Config, ConfigError, config_toml
from swarm.model.world import Slot, World
from swarm.report import print_summary
from swarm.results import build_result, run_succeeded, write_json_atomic, write_text_atomic

#: How long children get to exit on their own after the run, and after SIGTERM (s).
EXIT_GRACE_S = 10.0
TERM_GRACE_S = 3.0


def parse_rate(text: str) -> float | None:
    if text == "max":
        return None
    try:
        rate = float(text)
    except ValueError:
        rate = -1.0
    if not rate > 0 or rate != rate:
        raise ConfigError(f"--rate: must be 'max' or a number > 0 (got {text!r})")
    return rate


class ForkedProcess:
    """A node process forked by the forkserver, with the ``Popen`` calls we use."""

    def __init__(self, proc: multiprocessing.process.BaseProcess) -> None:
        self._proc = proc

    @property
    def pid(self) -> int:
        return int(self._proc.pid or 0)

    @property
    def returncode(self) -> int | None:
        return self._proc.exitcode

    def poll(self) -> int | None:
        return self._proc.exitcode

    def wait(self, timeout: float | None = None) -> int:
        self._proc.join(timeout)
        if self._proc.exitcode is None:
            raise subprocess.TimeoutExpired("swarm node", timeout or 0.0)
        return self._proc.exitcode

    def send_signal(self, signum: int) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid, signum)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


@dataclass
class Child:
    name: str
    proc: ForkedProcess
    log: Path


_forkserver: multiprocessing.context.BaseContext | None = None


def node_context() -> multiprocessing.context.BaseContext:
    """A forkserver that has imported the node code once: nodes start in milliseconds.

    The forkserver is exec'ed (it shares nothing with this process, which holds a
    zenoh session and must not fork) and forks each node before any session
    exists in it; every node opens its own session.
    """
    global _forkserver
    if _forkserver is None:
        from swarm.nodes.main import PRELOAD
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
        _forkserver = ctx
    return _forkserver


@dataclass
class Swarm:
    """The children of one run and how to reach them."""

    run: str
    endpoint: str
    config_path: Path
    out_dir: Path
    seed: int
    rate: float | None
    hold_open_s: float = 0.0
    children: list[Child] = field(default_factory=list)
    argv: dict[str, list[str]] = field(default_factory=dict)

    def node_cmd(self, role: str, *extra: str) -> list[str]:
        """The arguments of ``swarm node`` for one role of this run."""
        cmd = [role, str(self.config_path), "--run", self.run, "--connect", self.endpoint,
               "--seed", str(self.seed), "--with-parent"]
        return cmd + list(extra)

    def spawn(self, name: str, argv: list[str]) -> Child:
        from swarm.nodes.main import node_entry
        logs = self.out_dir / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        log = logs / f"{name}.log"
        if not log.exists():
            log.write_bytes(b"")
        proc = node_context().Process(target=node_entry, args=(argv, str(log)),
                                      name=f"swarm-{name}", daemon=False)
        proc.start()
        child = Child(name, ForkedProcess(proc), log)
        self.children = [c for c in self.children if c.name != name] + [child]
        self.argv[name] = argv
        return child

    def start_all(self, cfg: Config, record: bool) -> None:
        controllers = ["leader", *cfg.follower_ids, *cfg.scheduled_join_ids]
        expect = [f"{'leader' if r == 'leader' else 'follower'}/{r}" for r in controllers]
        if record:
            expect.append("recorder/recorder")
            self.spawn("recorder", self.node_cmd("recorder", "--out",
                                                 str(self.out_dir / "run.mcap")))
        self.spawn("planner", self.node_cmd("planner"))
        world_extra = [a for tok in expect for a in ("--expect", tok)]
        if self.rate is not None:
            world_extra += ["--rate", str(self.rate)]
        if self.hold_open_s:
            world_extra += ["--hold-open", str(self.hold_open_s)]
        self.spawn("world", self.node_cmd("world", *world_extra))
        for robot in controllers:
            role = "leader" if robot == "leader" else "follower"
            self.spawn(robot, self.node_cmd(role, "--robot", robot))

    def exited(self) -> list[Child]:
        """Children that have ended (with any exit code)."""
        return [c for c in self.children if c.proc.poll() is not None]

    def wait_all(self, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        for c in self.children:
            try:
                c.proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                return False
        return True

    def stop_all(self) -> None:
        """SIGTERM every child still running (the recorder last), then SIGKILL."""
        order = sorted(self.children, key=lambda c: c.name == "recorder")
        for c in order:
            if c.proc.poll() is None:
                c.proc.send_signal(signal.SIGTERM)
        if not self.wait_all(TERM_GRACE_S):
            for c in self.children:
                if c.proc.poll() is None:
                    c.proc.kill()
            self.wait_all(TERM_GRACE_S)

    @property
    def pids(self) -> dict[str, int]:
        return {c.name: c.proc.pid for c in self.children}


class LiveView:
    """What the launcher shows while a run goes: sim time, RTF, robots as they come and go."""

    def __init__(self, cfg: Config, run: str) -> None:
        self.cfg = cfg
        self.run = run
        self.world = World.from_config(cfg)
        self.tick = 0
        self.t = 0.0
        self.wall0 = time.monotonic()
        self.first_tick_wall: float | None = None
        self.status: dict[str, str] = {}
        self.notices: list[str] = []

    def on_clock(self, msg: dict[str, Any]) -> None:
        self.tick, self.t = int(msg["tick"]), float(msg["t"])
        if self.first_tick_wall is None:
            self.first_tick_wall = time.monotonic()
        for robot, pose in msg["poses"].items():
            self.world.poses[robot] = (pose[0], pose[1], pose[2])

    def on_event(self, kind: str, msg: dict[str, Any]) -> None:
        robot = msg.get("robot", "")
        if kind == "join":
            self.world.slots[robot] = Slot(float(msg["d"]), float(msg["phi"]))
            self.status[robot] = "joined"
        elif kind in ("leave", "leader_lost") and robot:
            self.status[robot] = "parked (controller gone)"
        elif kind == "rejoin":
            self.status[robot] = "rejoined"
        elif kind == "stale":
            self.status[robot] = "stale: stopped" if msg["stale"] else ""
        if kind in ("join", "leave", "leader_lost", "rejoin", "collision", "refused"):
            self.notice(f"t = {float(msg.get('t', 0.0)):6.2f} s  {kind} "
                        + " ".join(f"{k}={v}" for k, v in msg.items()
                                   if k in ("robot", "token", "a", "b", "reason")))

    def notice(self, text: str) -> None:
        self.notices = [*self.notices, text][-6:]

    def render(self) -> Group:
        wall = time.monotonic() - self.wall0
        rtf = self.t / wall if wall > 0 else 0.0
        head = Text(f"{self.cfg.name} · run {self.run} · sim {self.t:7.2f} s · tick "
                    f"{self.tick} · wall {wall:5.1f} s · real-time factor {rtf:5.1f}×")
        table = Table(show_header=True, header_style="bold")
        table.add_column("robot")
        table.add_column("pose", justify="right")
        table.add_column("to goal / slot m", justify="right")
        table.add_column("status")
        for rid, pose in self.world.poses.items():
            known = rid == "leader" or rid in self.world.slots
            dist = f"{self.world.distance_to_target(rid):.3f}" if known else "—"
            table.add_row(rid, f"{pose[0]:6.2f} {pose[1]:6.2f} {pose[2]:+.2f}", dist,
                          self.status.get(rid, ""))
        return Group(head, table, *(Text(n, style="yellow") for n in self.notices))


def _terminate_as_interrupt(_signum: int, _frame: Any) -> None:
    raise KeyboardInterrupt


def parse_restart(text: str) -> bool:
    if text not in ("no", "on-failure"):
        raise ConfigError(f"--restart: must be 'no' or 'on-failure' (got {text!r})")
    return text == "on-failure"


#: Restarts a child may get under --restart on-failure.
MAX_RESTARTS = 3


def run_up_distributed(cfg: Config, args: argparse.Namespace, out_dir: Path, seed: int,
                       console: Console) -> int:
    rate = parse_rate(args.rate)
    restart = parse_restart(getattr(args, "restart", "no"))
    hold_open = float(getattr(args, "wait_for_joins", 0.0) or 0.0)
    if hold_open < 0:
        raise ConfigError(f"--wait-for-joins: must be >= 0 (got {hold_open})")
    signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    out_dir.mkdir(parents=True, exist_ok=True)
    run = f"{cfg.name}-{os.getpid()}-{secrets.token_hex(3)}"
    if args.connect:
        session = open_session("client", connect=[args.connect])
        endpoint = args.connect
    else:
        endpoint = args.listen or f"tcp/127.0.0.1:{free_tcp_port()}"
        session = open_session("router", listen=[endpoint])
    keys = Keys(run)
    inbox: queue.Queue = queue.Queue()

    def on_sample(sample: zenoh.Sample) -> None:
        with contextlib.suppress(CodecError):
            inbox.put((str(sample.key_expr), decode(sample.payload.to_bytes())))

    subs = [session.declare_subscriber(keys.event("**"), on_sample),
            session.declare_subscriber(keys.clock, on_sample)]
    effective = out_dir / "config.toml"
    write_text_atomic(effective, config_toml(cfg))
    write_json_atomic(out_dir / "run.json", {"run_id": run, "endpoint": endpoint,
                                             "launcher": os.getpid()})
    swarm = Swarm(run, endpoint, effective.resolve(), out_dir, seed, rate, hold_open)
    view = LiveView(cfg, run)
    events: list[dict] = []
    restarts: dict[str, int] = {}
    reported: set[tuple[str, int]] = set()
    done: dict[str, Any] | None = None
    wall0 = time.monotonic()
    try:
        swarm.start_all(cfg, record=not args.no_record)
        write_json_atomic(out_dir / "pids.json", {"launcher": os.getpid(), **swarm.pids})
        with Live(view.render(), console=console, refresh_per_second=4,
                  transient=True) as live:
            last = 0.0
            while done is None:
                try:
                    key, msg = inbox.get(timeout=0.1)
                except queue.Empty:
                    key, msg = "", {}
                parts = keys.leaf(key) if key else [""]
                if parts[0] == "clock":
                    view.on_clock(msg)
                elif parts[0] == "event":
                    if parts[1] == "done":
                        done = msg
                        continue
                    events.append({"kind": parts[1], **{k: v for k, v in msg.items()
                                                          if k != "_v"}})
                    view.on_event(parts[1], msg)
                for child in swarm.exited():
                    if (child.name, child.proc.pid) in reported:
                        continue
                    if child.name == "world" and not inbox.empty():
                        break  # its last messages ("done") are still to be read
                    reported.add((child.name, child.proc.pid))
                    code = child.proc.returncode
                    events.append({"kind": "process_exit", "process": child.name,
                                   "exit_code": code, "t": view.t, "wall": time.time(),
                                   "log": str(child.log)})
                    view.notice(f"t = {view.t:6.2f} s  process {child.name} exited ({code})")
                    if child.name == "world":
                        console.print(f"[red]swarm: world exited ({code}) before the run "
                                      f"ended; see {child.log}[/]")
                        return 1
                    if restart and code != 0 and child.name != "recorder" and \
                            restarts.get(child.name, 0) < MAX_RESTARTS:
                        restarts[child.name] = restarts.get(child.name, 0) + 1
                        new = swarm.spawn(child.name, swarm.argv[child.name])
                        events.append({"kind": "restart", "process": child.name,
                                       "pid": new.proc.pid, "t": view.t,
                                       "wall": time.time()})
                        view.notice(f"t = {view.t:6.2f} s  restarted {child.name}")
                        write_json_atomic(out_dir / "pids.json",
                                          {"launcher": os.getpid(), **swarm.pids})
                if time.monotonic() - last > 0.25:
                    live.update(view.render())
                    last = time.monotonic()
        swarm.wait_all(EXIT_GRACE_S)
    except KeyboardInterrupt:
        console.print("swarm: interrupted; stopping every process")
        return 130
    finally:
        swarm.stop_all()
        for s in subs:
            s.undeclare()
        session.close()
    wall = time.monotonic() - wall0
    poses = {r: tuple(p) for r, p in done["poses"].items()}
    result = build_result(
        cfg, config_path=args.config, seed=seed, completed=bool(done["completed"]),
        ticks=int(done["ticks"]), sim_time_s=float(done["sim_time_s"]), wall_time_s=wall,
        poses=poses, collisions=done["collisions"],
        min_separation=float(done["min_separation_m"]),
        min_clearance=float(done["min_obstacle_clearance_m"]), mode="distributed",
        events=events, reason=str(done.get("reason", "")),
        slots={r: (v[0], v[1]) for r, v in done.get("slots", {}).items()},
        parked=list(done.get("parked", [])),
        extra={"run_id": run, "endpoint": endpoint, "rate": args.rate,
               "mcap": None if args.no_record else "run.mcap",
               "real_time_factor": float(done["sim_time_s"]) / wall,
               "startup_s": (view.first_tick_wall or wall0) - wall0,
               "lockstep_ticks_per_s": int(done["ticks"]) / max(
                   float(done.get("lockstep_wall_s", 0.0)), 1e-9)})
    write_json_atomic(out_dir / "result.json", result)
    print_summary(console, cfg, result)
    console.print(f"wrote {out_dir / 'result.json'}"
                  + ("" if args.no_record else f" and {out_dir / 'run.mcap'}"))
    return 0 if run_succeeded(result) else 1
