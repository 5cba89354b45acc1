"""The processes of a distributed run: start, watch, restart, stop.

Nodes are forked by a forkserver that has imported the node code once, so a
node starts in milliseconds (:mod:`swarm.runner.nodeserver`); every node opens its
own session.
"""

from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing
import multiprocessing.context
import multiprocessing.process
import os
import signal
import subprocess
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from swarm.bus.security import ISSUED_DIR
from swarm.config import Config
from swarm.nodes.main import NodeOptions
from swarm.runner.nodeserver import node_context

#: World writes the run's outcome here (in the run folder) before announcing it.
OUTCOME_FILE = "outcome.json"
#: How long children get to exit on their own after the run, and after SIGTERM (s).
EXIT_GRACE_S = 10.0
TERM_GRACE_S = 3.0
#: The child that may take longer to end than EXIT_GRACE_S: the recorder, niced, may
#: be behind the run on a busy machine, and ends once its log is whole
#: (:meth:`Swarm.wait_recorder`).
RECORDER = "recorder"
#: The child behind the router with the recorder: the router forwards world's messages
#: to both in one stream, blocking on congestion, so a recorder behind holds up world's
#: ``done`` to the planner too (seen: a planner stopped 10 s after the run on a machine
#: loaded to 9, its ``done`` queued behind the recorder's backlog).
PLANNER = "planner"
#: A recorder at work closes a chunk of its log every simulated second
#: (:data:`swarm.logs.writer.FLUSH_EVERY_S`): the launcher waits for it while its log
#: grows: it stops it once as long again as the run took (EXIT_GRACE_S at least) has
#: gone by and the log has not grown for LOG_STALL_S, longer than the recorder's own
#: wait at the end (:data:`swarm.nodes.recorder.WORLD_GONE_S`, for the last snapshots),
#: or once RECORDER_WAIT_FACTOR times that has gone by.
LOG_STALL_S = 20.0
RECORDER_WAIT_FACTOR = 10.0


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


@dataclass(frozen=True)
class Fork:
    """What a fork's processes start from: ``restore``, process -> its file of the
    snapshot; the recorder's ``metadata`` and ``prelude`` (key leaf, payload)."""

    restore: dict[str, str]
    metadata: dict[str, str]
    prelude: tuple[tuple[str, bytes], ...] = ()


@dataclass
class Child:
    """One node process: its name (``world``, ``f1``, ...), process and log file."""

    name: str
    proc: ForkedProcess
    log: Path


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
    secrets: Path | None = None  # --secure: every node's zenoh config is in here
    #: world's own endpoint for direct links (``--topology direct``): world listens on
    #: it, the controllers link to it besides the router (None: all through the router)
    world_link: str | None = None
    #: the direct links are low-latency ones (``swarm.bus.session.LOW_LATENCY``)
    low_latency: bool = False
    #: the config at ``config_path`` as the launcher read it, handed to every node it
    #: forks (:attr:`NodeOptions.parsed`)
    parsed: Config | None = None
    children: list[Child] = field(default_factory=list)
    options: dict[str, NodeOptions] = field(default_factory=dict)

    def node(self, role: str, robot: str = "", **extra: object) -> NodeOptions:
        """The options of one node of this run."""
        name = robot or role
        conf = None if self.secrets is None else str(self.secrets / f"{name}.json5")
        base = NodeOptions(role, str(self.config_path), self.run, robot=robot,
                           connect=(self.endpoint,), seed=self.seed, with_parent=True,
                           zenoh_config=conf, parsed=self.parsed)
        changes = {**self._links(role), **extra}  # NodeOptions fields, checked by replace
        return dataclasses.replace(base, **changes)  # type: ignore[arg-type]  # values: object

    def _links(self, role: str) -> dict[str, object]:
        """With :attr:`world_link`: world and the controllers are peers, and the
        lockstep's clock and commands go straight between them, not through the
        router (the others still get them from the router)."""
        if self.world_link is None:
            return {}
        if role == "world":
            return {"mode": "peer", "listen": (self.world_link,), "connect": (self.endpoint,),
                    "low_latency": self.low_latency}
        if role in ("leader", "follower", "pool"):
            return {"mode": "peer", "connect": (self.endpoint, self.world_link),
                    "low_latency": self.low_latency}
        return {}

    def spawn(self, name: str, opts: NodeOptions) -> Child:
        """Fork node ``name``; a child of that name already there is replaced."""
        from swarm.nodes.main import node_entry
        logs = self.out_dir / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        log = logs / f"{name}.log"
        if not log.exists():
            log.write_bytes(b"")
        opts = dataclasses.replace(opts, rejected_file=str(logs / f"{name}.rejected.json"))
        proc = node_context().Process(target=node_entry, args=(opts, str(log)),
                                      name=f"swarm-{name}", daemon=False)
        proc.start()
        child = Child(name, ForkedProcess(proc), log)
        self.children = [c for c in self.children if c.name != name] + [child]
        self.options[name] = opts
        return child

    def respawn(self, name: str) -> Child:
        """Start node ``name`` again with the options it had (a fork's controller as a
        new one: its snapshot is of the fork's first tick, long gone)."""
        return self.spawn(name, dataclasses.replace(self.options[name], restore=None))

    def start_all(self, controllers: list[str], record: bool,
                  viewer: tuple[str, int] | None = None, external: tuple[str, ...] = (),
                  pools: Mapping[str, tuple[str, ...]] | None = None,
                  fork: Fork | None = None) -> None:
        """Recorder (if ``record``), the viewer (if ``viewer``: its Foxglove host and
        port; world does not wait for it), planner, world, then every controller but
        those of ``external`` (world waits for their tokens all the same); the robots
        of ``pools`` (name -> followers, :mod:`swarm.runner.pools`) as one process a
        pool, the others each as its own; ``fork``: world and the controllers start
        from their files of the snapshot, the recorder writes the fork's metadata and
        prelude (a fork runs no pools: ``swarm up`` refuses both at once)."""
        expect = [f"{'leader' if r == 'leader' else 'follower'}/{r}" for r in controllers]
        restore = {} if fork is None else dict(fork.restore)
        if record:
            expect.append("recorder/recorder")
            recorder = self.node("recorder", out=str(self.out_dir / "run.mcap"))
            if fork is not None:
                recorder = dataclasses.replace(recorder, fork=tuple(fork.metadata.items()),
                                               prelude=fork.prelude)
            self.spawn("recorder", recorder)
        if viewer is not None:
            self.spawn("viewer", self.node("viewer", foxglove_host=viewer[0],
                                           foxglove_port=viewer[1]))
        self.spawn("planner", self.node("planner", recorded=record))
        issued = None if self.secrets is None else str(self.secrets / ISSUED_DIR)
        self.spawn("world", self.node("world", expect=tuple(expect), rate=self.rate,
                                      hold_open_s=self.hold_open_s,
                                      outcome=str(self.out_dir / OUTCOME_FILE),
                                      issued=issued, restore=restore.get("world"),
                                      pools=tuple((pools or {}).values())))
        pooled = {r for robots in (pools or {}).values() for r in robots}
        for robot in (r for r in controllers if r not in external and r not in pooled):
            role = "leader" if robot == "leader" else "follower"
            self.spawn(robot, self.node(role, robot, restore=restore.get(robot),
                                        recorded=record))
        for name, robots in (pools or {}).items():
            self.spawn(name, self.node("pool", name, robots=robots, recorded=record))

    def exited(self) -> list[Child]:
        """Children that have ended (with any exit code)."""
        return [c for c in self.children if c.proc.poll() is not None]

    def wait_all(self, timeout: float, besides: tuple[str, ...] = ()) -> bool:
        """Wait up to ``timeout`` s for every child (but those named in ``besides``) to
        end; whether they all did."""
        return _wait([c for c in self.children if c.name not in besides], timeout)

    def wait_recorder(self, log: Path, floor_s: float, cap_s: float,
                      stall_s: float = LOG_STALL_S) -> bool:
        """Wait for the recorder (if any) to end: ``floor_s`` s at least, and on while
        its ``log`` grows (``stall_s`` s without the log growing, or ``cap_s`` s in all,
        and it is left to stop); whether it ended (or there is none). A recorder behind
        the run (seen: 195 ticks behind at the run's end on a machine running four test
        workers; 142 ticks, at a third of the run's pace, on one loaded to 9) had been
        stopped while it was still logging, after a fixed wait, its log cut short."""
        recorder = [c for c in self.children if c.name == RECORDER]
        return not recorder or wait_while_growing(lambda s: _wait(recorder, s),
                                                  lambda: file_size(log), stall_s, cap_s,
                                                  floor_s)

    def stop_all(self) -> None:
        """SIGTERM every child still running at once, SIGKILL what outlives TERM_GRACE_S.

        The recorder finalises its file on SIGTERM (a stop on a signal is the
        same clean exit as the end of a run); stopping it after the others
        would make Ctrl-C wait for them twice over.
        """
        for c in self.children:
            if c.proc.poll() is None:
                c.proc.send_signal(signal.SIGTERM)
        if not self.wait_all(TERM_GRACE_S):
            for c in self.children:
                if c.proc.poll() is None:
                    c.proc.kill()
            self.wait_all(TERM_GRACE_S)

    @property
    def pids(self) -> dict[str, int]:
        """Every child's pid, by name."""
        return {c.name: c.proc.pid for c in self.children}


def file_size(path: Path) -> int:
    """``path``'s size in bytes; -1 while it does not exist."""
    try:
        return path.stat().st_size
    except OSError:
        return -1


def wait_while_growing(ended_within: Callable[[float], bool], size: Callable[[], int],
                       stall_s: float, cap_s: float, floor_s: float = 0.0,
                       poll_s: float = 0.25, clock: Callable[[], float] = time.monotonic
                       ) -> bool:
    """Whether a process ended (``ended_within(s)``: it did within ``s`` s) before
    ``floor_s`` had passed and its output (``size()``) had gone ``stall_s`` s without
    changing, or ``cap_s`` s in all."""
    start = changed = clock()
    seen = size()
    while not ended_within(poll_s):
        now = clock()
        if (current := size()) != seen:
            seen, changed = current, now
        if (now - start >= floor_s and now - changed >= stall_s) or now - start >= cap_s:
            return False
    return True


def _wait(children: list[Child], timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    for c in children:
        try:
            c.proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            return False
    return True
