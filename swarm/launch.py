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

import tomli_w
import zenoh
from rich.console import Console, Group
from rich.live import Live
from rich.table import Table
from rich.text import Text

from swarm.bus.codec import CodecError, decode
from swarm.bus.keys import Keys
from swarm.bus.session import free_tcp_port, open_session
from swarm.config import Config, ConfigError, config_document
from swarm.model.world import World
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
    children: list[Child] = field(default_factory=list)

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
        log.write_bytes(b"")
        proc = node_context().Process(target=node_entry, args=(argv, str(log)),
                                      name=f"swarm-{name}", daemon=False)
        proc.start()
        child = Child(name, ForkedProcess(proc), log)
        self.children.append(child)
        return child

    def start_all(self, cfg: Config, record: bool) -> None:
        expect = ["leader/leader"] + [f"follower/{f}" for f in cfg.follower_ids]
        if record:
            expect.append("recorder/recorder")
            self.spawn("recorder", self.node_cmd("recorder", "--out",
                                                 str(self.out_dir / "run.mcap")))
        self.spawn("planner", self.node_cmd("planner"))
        world_extra = [a for tok in expect for a in ("--expect", tok)]
        if self.rate is not None:
            world_extra += ["--rate", str(self.rate)]
        self.spawn("world", self.node_cmd("world", *world_extra))
        self.spawn("leader", self.node_cmd("leader", "--robot", "leader"))
        for fid in cfg.follower_ids:
            self.spawn(fid, self.node_cmd("follower", "--robot", fid))

    def failed(self) -> list[Child]:
        return [c for c in self.children if c.proc.poll() not in (None, 0)]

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
    """What the launcher shows while a run goes: sim time, RTF, distances."""

    def __init__(self, cfg: Config, run: str) -> None:
        self.cfg = cfg
        self.run = run
        self.world = World.from_config(cfg)
        self.tick = 0
        self.t = 0.0
        self.wall0 = time.monotonic()
        self.first_tick_wall: float | None = None

    def on_clock(self, msg: dict[str, Any]) -> None:
        self.tick, self.t = int(msg["tick"]), float(msg["t"])
        for robot, pose in msg["poses"].items():
            self.world.poses[robot] = (pose[0], pose[1], pose[2])
        if self.first_tick_wall is None:
            self.first_tick_wall = time.monotonic()

    def render(self) -> Group:
        wall = time.monotonic() - self.wall0
        rtf = self.t / wall if wall > 0 else 0.0
        head = Text(f"{self.cfg.name} · run {self.run} · sim {self.t:7.2f} s · tick "
                    f"{self.tick} · wall {wall:5.1f} s · real-time factor {rtf:5.1f}×")
        table = Table(show_header=True, header_style="bold")
        table.add_column("robot")
        table.add_column("pose", justify="right")
        table.add_column("to goal / slot m", justify="right")
        for rid, pose in self.world.poses.items():
            table.add_row(rid, f"{pose[0]:6.2f} {pose[1]:6.2f} {pose[2]:+.2f}",
                          f"{self.world.distance_to_target(rid):.3f}")
        return Group(head, table)


def _terminate_as_interrupt(_signum: int, _frame: Any) -> None:
    raise KeyboardInterrupt


def run_up_distributed(cfg: Config, args: argparse.Namespace, out_dir: Path, seed: int,
                       console: Console) -> int:
    rate = parse_rate(args.rate)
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
    write_text_atomic(effective, tomli_w.dumps(config_document(cfg)))
    swarm = Swarm(run, endpoint, effective.resolve(), out_dir, seed, rate)
    view = LiveView(cfg, run)
    events: list[dict] = []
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
                    else:
                        events.append({"kind": parts[1], **{k: v for k, v in msg.items()
                                                              if k != "_v"}})
                dead = swarm.failed()
                if dead and done is None:
                    names = ", ".join(f"{c.name} (exit {c.proc.returncode}, see {c.log})"
                                      for c in dead)
                    console.print(f"[red]swarm: a process failed: {names}[/]")
                    return 1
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
        events=events, extra={"run_id": run, "endpoint": endpoint, "rate": args.rate,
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
