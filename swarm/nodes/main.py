"""Run one role of a swarm as this process, from typed options.

``swarm node ROLE CONFIG`` (the command line builds :class:`NodeOptions`) and
``swarm up`` (which forks each node from its forkserver with the same options)
both end in :func:`run_node`.
"""

from __future__ import annotations

import os
import signal
import sys
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from swarm.bus.security import SecureConnectError
from swarm.bus.session import use_node_runtime
from swarm.config import Config, ConfigError, law_spec, load_config, to_scenario
from swarm.files import private_run_files, write_json_atomic
from swarm.model.scenario import Scenario
from swarm.nodes import base
from swarm.nodes.base import (
    ROUTER_WAIT_S,
    STARTUP_TIMEOUT_S,
    Node,
    NodeStopped,
    block_signals,
    exit_with_parent,
)

#: Every role; world waits for none of "viewer" (it declares no token) and for a pool's
#: robots, not the pool (it declares a follower token per robot, none of its own).
ROLES = ("world", "planner", "leader", "follower", "pool", "recorder", "viewer")
#: The roles that run followers' laws.
LAW_ROLES = ("follower", "pool")


@dataclass(frozen=True)
class NodeOptions:
    """One node: its role, config, run id, zenoh endpoints and role-specific options.

    ``low_latency``: ask for zenoh's low-latency transport (world and the controllers
    of the launcher's direct links, ``swarm.bus.session.LOW_LATENCY``);
    ``recorded``: the run has a recorder (a controller's or a pool's snapshots go to it:
    it waits for the recorder's subscription before it announces itself, so that
    its first snapshot is not put before the recorder is known to it; the planner,
    whose path goes to it, waits so before it answers plans);
    ``rate``: world's real-time factor (None: as fast as the lockstep allows);
    ``expect``: the ``role/robot`` tokens world waits for before tick 0;
    ``hold_open_s``: world does not end the run before this simulated time;
    ``out``: the recorder's MCAP file; ``outcome``: where world writes the run's
    outcome (its ``done`` payload, JSON) before it announces it, so the launcher
    takes it from world and not from the bus; ``issued``: the folder of the spare
    identities handed out (``swarm up --secure``), so that world takes a spawn only from
    one of them (docs/security.md); ``rejected_file``: where the node
    writes its final count of refused payloads per key kind (JSON) when it ends;
    ``zenoh_config``: the node's own zenoh config (JSON5; ``--secure`` runs write
    one per process); ``with_parent``: exit when the launcher dies;
    ``foxglove_host``/``foxglove_port``: where the viewer serves Foxglove's WebSocket
    protocol; ``law``: a follower's law instead of the config's (``--law``);
    ``parsed``: ``config`` as the launcher read and checked it, so that a
    node it forks need not read it again (at 128 followers parsing the file took
    20 ms in each of the 131 processes, most of their start-up);
    ``router_wait_s``: how long a client or ``zenoh_config`` node waits for a router
    not up yet (:data:`~swarm.nodes.base.ROUTER_WAIT_S`); ``world_wait_s``: how long a
    node waits for world's token (:data:`~swarm.nodes.base.STARTUP_TIMEOUT_S`);
    ``robots``: a pool's followers (``robot`` is then the pool's own name, that of
    its reports and, under ``--secure``, of its identity: :mod:`swarm.nodes.pool`);
    ``pools``: world's, the followers of each pool of the run (a process's robots,
    parked together when one of their tokens goes).
    ``restore``: a fork's world or controller starts from its part of the snapshot
    in this file (``swarm.runner.fork``: ``codec.restore_msg``); ``fork``: the
    recorder of a fork writes it as the log's ``fork`` metadata (parent run, file,
    tick), and ``prelude`` (key leaf, payload) first (the parent's path).
    """

    role: str
    config: str
    run: str
    robot: str = ""
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    mode: str = "client"
    low_latency: bool = False
    recorded: bool = False
    seed: int | None = None
    rate: float | None = None
    expect: tuple[str, ...] = field(default_factory=tuple)
    hold_open_s: float = 0.0
    out: str | None = None
    outcome: str | None = None
    issued: str | None = None
    rejected_file: str | None = None
    zenoh_config: str | None = None
    with_parent: bool = False
    foxglove_host: str = "127.0.0.1"
    foxglove_port: int = 8765
    law: str | None = None
    robots: tuple[str, ...] = ()
    pools: tuple[tuple[str, ...], ...] = ()
    restore: str | None = None
    fork: tuple[tuple[str, str], ...] = ()
    prelude: tuple[tuple[str, bytes], ...] = ()
    router_wait_s: float = ROUTER_WAIT_S
    world_wait_s: float = STARTUP_TIMEOUT_S
    parsed: Config | None = field(default=None, compare=False, repr=False)

    @property
    def robot_id(self) -> str:
        """The robot this node drives: ``--robot``, else the role's own name."""
        return self.robot or ("" if self.role == "follower" else self.role)


def node_entry(opts: NodeOptions, log_path: str) -> None:
    """A node process forked by ``swarm up`` (multiprocessing's forkserver).

    Detaches from the terminal's process group (Ctrl-C goes to the launcher,
    which stops the nodes), sends its output to ``log_path`` and runs the node;
    its exit code is the node's.
    """
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the forkserver's (forkserver_guard)
    use_node_runtime()  # before this process's first session
    private_run_files()  # the forkserver has the user's umask; the run's files do not
    os.setsid()
    fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)  # the forkserver's SIGUSR1 handler writes to fd 2: the log now
    try:
        code = run_node(opts)
    except ConfigError as exc:
        print(f"swarm node: error: {exc}", file=sys.stderr)
        code = 2
    sys.exit(code)


def run_node(opts: NodeOptions) -> int:
    """Run the node until the run ends or it is stopped; its exit code."""
    block_signals()
    # only a follower runs a law: the other roles need not import its module
    cfg = opts.parsed if opts.parsed is not None else \
        load_config(opts.config, laws=opts.role in LAW_ROLES)
    sc = to_scenario(cfg)
    seed = cfg.sim.seed if opts.seed is None else opts.seed
    robot = opts.robot_id
    if (refusal := _robots_refusal(opts, sc)) is not None:
        print(f"swarm node: error: {refusal}", file=sys.stderr)
        return 2
    if opts.role in LAW_ROLES and opts.law is not None:
        from swarm.model.laws.contract import LawError
        from swarm.model.runtime import follower_driver
        try:  # before any session: a law that cannot be had is a bad flag
            for follower in opts.robots or (robot,):
                follower_driver(sc, follower, law=law_spec(cfg, opts.law, {}))
        except LawError as exc:
            print(f"swarm node: error: --law: {exc}", file=sys.stderr)
            return 2
    node = None
    try:
        if opts.with_parent:
            exit_with_parent(base.forkserver_pid)
        try:
            node = Node.open(opts.role, robot, opts.run, opts.mode, list(opts.connect),
                             list(opts.listen), opts.zenoh_config, opts.low_latency,
                             opts.router_wait_s)
            node.recorded, node.world_wait_s = opts.recorded, opts.world_wait_s
        except SecureConnectError as exc:
            print(f"swarm node {opts.role}: error: {exc}", file=sys.stderr)
            return 2
        except zenoh.ZError as exc:
            print(f"swarm node {opts.role}: error: cannot open a zenoh session "
                  f"({', '.join(opts.connect + opts.listen) or 'no endpoint'}): {exc}",
                  file=sys.stderr)
            return 2
        _run_role(node, opts, cfg, sc, seed)
    except NodeStopped as exc:
        if not exc.ok or str(exc).startswith("signal"):
            print(f"swarm node {opts.role} {robot}: stopped: {exc}", file=sys.stderr)
        return 0 if exc.ok else 1
    finally:
        if node is not None:
            if opts.rejected_file:  # before closing: a close past its deadline exits
                write_json_atomic(Path(opts.rejected_file), node.rejected_totals())
            node.close()
    return 0


def _robots_refusal(opts: NodeOptions, sc: Scenario) -> str | None:
    """Why the robots of a follower or pool node are not the config's, if they are not."""
    if opts.role not in LAW_ROLES:
        return None
    if opts.role == "pool" and not opts.robots:
        return "--robots: a pool drives at least one follower (--robots f1,f2,...)"
    if opts.role == "follower" and opts.robots:
        return "--robots: a follower drives one robot (--robot); a pool drives several"
    if len(set(opts.robots)) != len(opts.robots):
        return f"--robots: a robot appears twice in {','.join(opts.robots)}"
    for robot in opts.robots or (opts.robot_id,):
        if sc.slot_of(robot) is None:
            known = sc.follower_ids + sc.scheduled_join_ids
            flag = "--robots" if opts.robots else "--robot"
            return (f"{flag}: {robot!r} is not a follower of {opts.config} "
                    f"({', '.join(known)}); use swarm join for a new one")
    return None


def _run_role(node: Node, opts: NodeOptions, cfg: Config, sc: Scenario, seed: int) -> None:
    if opts.role == "world":
        from swarm.nodes.world import run_world
        run_world(node, cfg, opts.rate, list(opts.expect), seed, opts.hold_open_s,
                  opts.outcome, opts.issued, opts.restore, opts.pools)
    elif opts.role == "planner":
        from swarm.nodes.planner import run_planner
        run_planner(node, sc)
    elif opts.role == "leader":
        from swarm.nodes.controller import run_leader
        run_leader(node, sc, seed, _hangs(cfg, opts.robot_id), opts.restore)
    elif opts.role == "follower":
        from swarm.nodes.controller import run_follower
        law = None if opts.law is None else law_spec(cfg, opts.law, {})
        run_follower(node, sc, seed, hangs=_hangs(cfg, opts.robot_id), law=law,
                     restore=opts.restore)
    elif opts.role == "pool":
        from swarm.nodes.pool import run_pool
        law = None if opts.law is None else law_spec(cfg, opts.law, {})
        hangs = [h for robot in opts.robots for h in _hangs(cfg, robot)]
        run_pool(node, sc, seed, opts.robots, hangs, law)
    elif opts.role == "viewer":
        from swarm.nodes.viewer import run_viewer
        run_viewer(node, Path(opts.config).read_text(encoding="utf-8"), opts.foxglove_host,
                   opts.foxglove_port)
    else:
        from swarm.nodes.recorder import run_recorder
        out = Path(opts.out or "run.mcap")
        run_recorder(node, out, Path(opts.config).read_text(encoding="utf-8"),
                     opts.config, seed, dict(opts.fork), opts.prelude)


def _hangs(cfg: Config, robot: str) -> list[tuple[float, float]]:
    """The injected hangs of ``robot``'s loop: (at sim s, for wall s)."""
    return [(h.at_s, h.wall_s) for h in cfg.faults.hangs if h.robot == robot]
