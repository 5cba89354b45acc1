"""Bus benchmark: the lockstep with real processes, framework against raw zenoh.

    python tools/bench/bench_bus.py [--followers 1,4,16,64] [--ticks 300] [--transport tcp]
                                    [--repeat 1] [--cpu] [--method] [--json bus.json]
                                    [--no-exp7] [--raw-low-latency] [--raw-node-runtime]

For each follower count N it runs, in the same session and on the same
machine, (a) ``swarm up`` on the column scenario (leader + N follower
processes, world, planner; no recorder, since the raw script has none) for a
fixed number of ticks, and (b) tools/bench/raw_lockstep.py: a minimal zenoh
script with the same message pattern (per tick a clock carrying every pose, then one
poses message; one command back from each of the N + 1 controllers), no
framework. Both run twice: everything through the router (``--topology star``)
and with world and the controllers linked directly (``--topology direct``, the
default of ``swarm up``; the raw script's world then listens on an endpoint of
its own the same way), on TCP loopback or (``--transport unix``) Unix sockets.
It prints lockstep ticks/s of each, the cost-per-tick ratios framework / raw of the
same topology, and what the direct links gain each; with ``--cpu``, also the CPU per
tick of each role inside the lockstep (direct links), framework beside raw: where
the framework's extra cost goes; with ``--method``, also the raw script running the
paper's method itself (swarm's model layer: the control laws, eq. (1), the contact
check; none of the bus, nodes or launcher), whose final poses must be ``swarm up``'s
bit for bit: what the framework's own layers cost, beside the method's (with
``--cpu`` too, by role). This machine's speed can change by 2× within seconds:
``--repeat R`` measures R rounds (framework and raw back to back in each) and prints
medians, and the range of the per-round ratios. It also measures exp7 end to end at
--rate max (start-up included; real-time factor = simulated s / wall s, with and
without the recorder) and the resident memory of one follower process. ``--json``
also writes the rows (for ``plot_scale.py --bus``); ``--no-exp7`` leaves out exp7
and the memory figure. swarm's direct links are low-latency ones
(``swarm.bus.session.LOW_LATENCY``); the raw script's are zenoh's default, plain
zenoh as a user would write it, unless ``--raw-low-latency``; and the raw script runs
on zenoh's own runtime, unless ``--raw-node-runtime`` puts it on swarm's node runtime
(``swarm.bus.session.NODE_RUNTIME``), which swarm's nodes run on."""

from __future__ import annotations

import argparse
import json
import os
import select
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import tomli_w  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from swarm.bus.session import NODE_RUNTIME, free_tcp_port, open_session  # noqa: E402
from swarm.config import load_config, to_scenario  # noqa: E402
from swarm.runner.result import read_result  # noqa: E402
from tools.bench.bench_scale import cpu_s, steady_cpu_of_run, steady_cpu_per_tick  # noqa: E402
from tools.bench.scenarios import column_scenario  # noqa: E402

PY = sys.executable
RAW = str(ROOT / "tools" / "bench" / "raw_lockstep.py")


#: How often --cpu reads the processes' CPU times (s).
SAMPLE_S = 0.1
#: The longest one run of either side may take (s).
RUN_TIMEOUT_S = 900.0


def column_config(n: int, ticks: int, work: Path) -> Path:
    """The column of ``n`` followers as a config file in ``work``, ending after ``ticks``."""
    doc = column_scenario(n)
    doc["sim"] = {"max_time_s": ticks * 0.05, "dt": 0.05}
    # far: the run ends on time, after `ticks` (the leader drives under 0.5 m/s)
    doc["leader"]["goal"] = [max(60.5, 10.5 + 0.5 * ticks * 0.05), 0.5, 0.0]
    cfg = work / f"column{n}.toml"
    cfg.write_text(tomli_w.dumps(doc))
    return cfg


def framework_rate(n: int, ticks: int, work: Path, transport: str, topology: str,
                   cpu: bool = False) -> tuple[float, dict[str, float], dict[str, Any]]:
    """Lockstep ticks/s of ``swarm up``, (``cpu``) its CPU per tick by role inside the
    lockstep (ms; bench_scale's window; empty for a run too short for one), and its
    final poses."""
    cfg = column_config(n, ticks, work)
    out = work / f"out{n}-{transport}-{topology}"
    shutil.rmtree(out, ignore_errors=True)  # the last round's
    printed = work / f"out{n}-{transport}-{topology}.txt"
    with printed.open("w") as sink:
        proc = subprocess.Popen([PY, "-m", "swarm.cli", "up", str(cfg), "--no-record",
                                 "--out", str(out), "--local-transport", transport,
                                 "--topology", topology],
                                stdout=sink, stderr=subprocess.DEVNULL, cwd=ROOT)
    launched = time.monotonic()
    spawned = 0.0  # when pids.json was seen (s since launch)
    pids: dict[str, int] = {}  # (the launcher's own pid is in it: it holds the router)
    series: list[tuple[float, dict[str, float]]] = []
    try:
        while proc.poll() is None:
            if time.monotonic() - launched > RUN_TIMEOUT_S:
                raise RuntimeError(f"framework run not over after {RUN_TIMEOUT_S:g} s")
            time.sleep(SAMPLE_S)
            if cpu and not pids and (out / "pids.json").exists():
                pids = json.loads((out / "pids.json").read_text())
                spawned = time.monotonic() - launched
            if cpu:
                series.append((time.monotonic() - launched, cpu_now(pids)))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    result = read_result(out / "result.json")
    if result.ticks != ticks:
        raise RuntimeError(f"framework run ended at tick {result.ticks}: "
                           f"{printed.read_text()[-500:]}")
    steady = steady_cpu_of_run(series, result, spawned) if cpu else {}
    poses = {r.id: list(r.final_pose) for r in result.robots}
    assert result.lockstep_ticks_per_s is not None, "a distributed run's result has it"
    return result.lockstep_ticks_per_s, steady, poses


def check_same_poses(n: int, framework: dict[str, Any], raw: dict[str, Any] | None) -> None:
    """The raw script's method ended where ``swarm up`` did, bit for bit (else it did
    other work, and the ratio would mean nothing)."""
    assert raw is not None
    for robot in framework.keys() | raw.keys():
        if framework.get(robot) != raw.get(robot):
            raise RuntimeError(f"the raw script's method at {n} followers ended elsewhere "
                               f"than swarm up: {robot} at {raw.get(robot)}, not "
                               f"{framework.get(robot)}")


def cpu_now(pids: dict[str, int]) -> dict[str, float]:
    """CPU time so far (s) of each process still there."""
    return {name: c for name, pid in pids.items() if (c := cpu_s(pid)) is not None}


def local_endpoint(transport: str, work: Path, name: str) -> str:
    """A fresh endpoint on ``transport`` (a free TCP port, or a socket in ``work``)."""
    return (f"tcp/127.0.0.1:{free_tcp_port()}" if transport == "tcp"
            else f"unixsock-stream/{work}/{name}.sock")


def raw_env(node_runtime: bool) -> dict[str, str]:
    """The environment of the raw script's processes: with ``node_runtime``
    (--raw-node-runtime) zenoh on swarm's node runtime (``ZENOH_RUNTIME``), as swarm's
    nodes run; the router (in this process, as the launcher's is in its own) keeps
    zenoh's default either way."""
    env = dict(os.environ)
    if node_runtime and not env.get("ZENOH_RUNTIME", "").strip():
        env["ZENOH_RUNTIME"] = NODE_RUNTIME
    return env


def raw_rate(n: int, ticks: int, transport: str, topology: str, work: Path,
             cpu: bool = False, method: Path | None = None, node_runtime: bool = False
             ) -> tuple[float, dict[str, float], dict[str, Any] | None]:
    """Ticks/s of the raw script, (``cpu``) its CPU per tick inside the lockstep (ms;
    ``world`` and all ``controllers``; the router, in this process beside the
    sampling, is not counted), and with ``method`` (the run's config) the raw script
    running the paper's method of that config, whose final poses it also returns;
    ``node_runtime``: on swarm's node runtime (:func:`raw_env`)."""
    endpoint = local_endpoint(transport, work, f"raw{n}-{topology}")
    world_link = ([local_endpoint(transport, work, f"raw{n}-world")]
                  if topology == "direct" else [])
    router = open_session("router", listen=[endpoint])
    procs: list[subprocess.Popen[str]] = []
    if method is None:
        ctrl_args = [["ctrl", endpoint, f"r{i}"] for i in range(n + 1)]
        world_args = ["world", endpoint, str(n + 1), str(ticks)]
    else:
        robots = ["leader", *to_scenario(load_config(method)).follower_ids]
        ctrl_args = [["method-ctrl", str(method), endpoint, r] for r in robots]
        world_args = ["method-world", str(method), endpoint, str(ticks)]
    env = raw_env(node_runtime)
    try:
        procs += [subprocess.Popen([PY, RAW, *args, *world_link], text=True, env=env)
                  for args in ctrl_args]
        world = subprocess.Popen([PY, RAW, *world_args, *world_link],
                                 stdout=subprocess.PIPE, text=True, env=env)
        procs.append(world)
        assert world.stdout is not None
        waited = time.monotonic()
        while not select.select([world.stdout], [], [], 1.0)[0]:  # until "start"
            gone = [c.args for c in procs if c.poll() is not None]
            if gone:
                raise RuntimeError(f"the raw script ended before it started: {gone[0]}")
            if time.monotonic() - waited > RUN_TIMEOUT_S:
                raise RuntimeError(f"the raw script did not start in {RUN_TIMEOUT_S:g} s")
        world.stdout.readline()  # "start": every controller is there
        pids = {"world": world.pid, **{f"f{i}": c.pid for i, c in enumerate(procs[:-1])}}
        start = time.monotonic()
        series: list[tuple[float, dict[str, float]]] = []
        while cpu and world.poll() is None and time.monotonic() - start < RUN_TIMEOUT_S:
            series.append((time.monotonic() - start, cpu_now(pids)))
            time.sleep(SAMPLE_S)
        printed = world.communicate(timeout=RUN_TIMEOUT_S)[0].splitlines()
        rate = float(printed[0])
        for c in procs:
            c.wait(30)
        # the window: from 0.3 s after "start" to 0.3 s before the last tick
        steady = steady_cpu_per_tick(series, 0.0, 0.0, ticks, rate, lead_s=0.3,
                                     margin_s=0.3) if cpu else {}
        return rate, steady, json.loads(printed[1]) if method is not None else None
    finally:
        for c in procs:
            if c.poll() is None:
                c.kill()
                c.wait()
        router.close()


def exp7_end_to_end(work: Path, record: bool) -> tuple[float, float]:
    out = work / f"exp7-{'rec' if record else 'norec'}"
    args = [PY, "-m", "swarm.cli", "up", str(ROOT / "configs" / "exp7.toml"), "--out", str(out)]
    if not record:
        args.append("--no-record")
    t0 = time.monotonic()
    subprocess.run(args, capture_output=True, cwd=ROOT, timeout=300, check=True)
    wall = time.monotonic() - t0
    return read_result(out / "result.json").sim_time_s / wall, wall


def follower_rss_mb(work: Path) -> float:
    out = work / "rss"
    proc = subprocess.Popen([PY, "-m", "swarm.cli", "up", str(ROOT / "configs" / "exp7.toml"),
                             "--rate", "1", "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, cwd=ROOT)
    try:
        deadline = time.monotonic() + 60
        while not (out / "pids.json").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(5.0)  # in the lockstep for a while
        pid = json.loads((out / "pids.json").read_text())["f1"]
        status = Path(f"/proc/{pid}/status").read_text()
        rss_kb = next(int(line.split()[1]) for line in status.splitlines()
                      if line.startswith("VmHWM:"))
        return rss_kb / 1024
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(30)


def medians(rounds: list[tuple[float, float]]) -> tuple[float, float, str]:
    """Median framework and raw ticks/s of the rounds, and the ratio's cell: the median
    of each round's framework / raw cost per tick (raw ticks/s over framework's, the
    two measured back to back) and, over several rounds, their range."""
    ratios = sorted(raw / fw for fw, raw in rounds)
    cell = f"{statistics.median(ratios):.2f}×"
    if len(ratios) > 1:
        cell += f" ({ratios[0]:.2f}–{ratios[-1]:.2f})"
    return (statistics.median(fw for fw, _ in rounds),
            statistics.median(raw for _, raw in rounds), cell)


def cpu_cells(n: int, rounds: list[tuple[dict[str, float], dict[str, float]]]) -> list[str]:
    """The CPU table's cells after the follower count: framework / the raw side, ms
    per tick, each the median over the rounds that had a window."""
    if not rounds:
        return ["run too short", "–", "–", "–", "–"]

    def med(side: int, role: str) -> float:
        return statistics.median(r[side].get(role, 0.0) for r in rounds)
    framework = {k: med(0, k) for k in ("world", "controllers", "launcher")}
    raw = {k: med(1, k) for k in ("world", "controllers")}

    def pair(a: float, b: float) -> str:
        return f"{a:.2f} / {b:.2f}"
    fc, rc = framework.get("controllers", 0.0), raw.get("controllers", 0.0)
    return [pair(framework.get("world", 0.0), raw.get("world", 0.0)),
            pair(fc / (n + 1), rc / (n + 1)), pair(fc, rc),
            f"{framework.get('launcher', 0.0):.2f} / –",
            pair(sum(framework.values()), sum(raw.values()))]


def cpu_table_of(baseline: str) -> Table:
    """The CPU table of the framework against ``baseline`` (its rows: :func:`cpu_cells`)."""
    table = Table(title="CPU per tick inside the lockstep, direct links (ms; user + system): "
                        f"framework / {baseline} (the raw side's router, in the bench "
                        "process, not counted)")
    for col in ("followers", "world", "one controller", "all controllers",
                "launcher + router", "total", "wall per tick"):
        table.add_column(col, justify="right")
    return table


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--followers", default="1,4,16,64")
    parser.add_argument("--ticks", type=int, default=300)
    parser.add_argument("--transport", choices=("tcp", "unix"), default="tcp",
                        help="how the processes reach the router (and world, direct)")
    parser.add_argument("--json", type=Path, help="also write the rows here")
    parser.add_argument("--no-exp7", action="store_true",
                        help="only the lockstep rows: no exp7 end to end, no memory figure")
    parser.add_argument("--repeat", type=int, default=1,
                        help="rounds per follower count, framework and raw back to back in "
                             "each: medians, and the range of the ratios")
    parser.add_argument("--cpu", action="store_true",
                        help="also where the CPU goes inside the lockstep, direct links: "
                             "ms per tick by role, framework and raw (runs must be long "
                             "enough for a window: a few seconds of lockstep each; only "
                             "the direct runs are sampled; the planner, idle, and the raw "
                             "side's router, in this process, are not counted)")
    parser.add_argument("--method", action="store_true",
                        help="also the raw script running the paper's method with swarm's "
                             "model layer (direct links): what the framework's own layers "
                             "cost beside the method itself; its final poses must be "
                             "swarm up's, bit for bit; with --cpu, its CPU per tick by "
                             "role beside the framework's too")
    parser.add_argument("--raw-low-latency", action="store_true",
                        help="the raw script's direct links on zenoh's low-latency "
                             "transport too, as swarm's are (the default is zenoh's own "
                             "transport: plain zenoh as a user would write it)")
    parser.add_argument("--raw-node-runtime", action="store_true",
                        help="the raw script's processes on swarm's node runtime too "
                             "(ZENOH_RUNTIME = swarm.bus.session.NODE_RUNTIME: zenoh on "
                             "one worker thread), as swarm's nodes run; the default is "
                             "zenoh's own runtime")
    return parser.parse_args()


@dataclass
class Tables:
    """The tables the rounds fill: ticks/s, CPU by role, the method's."""

    ticks: Table
    cpu: Table
    method: Table
    method_cpu: Table


def make_tables(args: argparse.Namespace) -> Tables:
    rounds = f"; medians of {args.repeat} rounds" if args.repeat > 1 else ""
    table = Table(title=f"lockstep ticks/s, {args.ticks} ticks, every controller its own "
                        f"process, {args.transport}"
                        + ("; raw direct links low-latency" if args.raw_low_latency else "")
                        + ("; raw on the node runtime" if args.raw_node_runtime else "")
                        + rounds)
    for col in ("followers", "framework star", "raw star", "framework / raw (star)",
                "framework direct", "raw direct", "framework / raw (direct)",
                "direct gain framework", "direct gain raw"):
        table.add_column(col, justify="right")
    method_table = Table(title="the framework against raw zenoh running the same method "
                               "(direct links; ticks/s" + (f", medians of {args.repeat} "
                               "rounds" if args.repeat > 1 else "") + ")")
    for col in ("followers", "framework", "raw", "raw + method", "framework / raw",
                "framework / raw + method", "raw + method / raw"):
        method_table.add_column(col, justify="right")
    return Tables(table, cpu_table_of("raw"), method_table, cpu_table_of("raw + method"))


@dataclass
class Rounds:
    """What the rounds at one follower count measured."""

    runs: dict[str, list[tuple[float, float]]] = field(
        default_factory=lambda: {"star": [], "direct": []})  # (framework, raw) ticks/s
    cpus: list[tuple[dict[str, float], dict[str, float]]] = field(default_factory=list)
    methods: list[tuple[float, float]] = field(default_factory=list)  # (fw, raw + method)
    method_cpus: list[tuple[dict[str, float], dict[str, float]]] = field(
        default_factory=list)


def measure(n: int, args: argparse.Namespace, work: Path, status: Any) -> Rounds:
    """Every round at ``n`` followers: framework, then the raw sides in turns."""
    got = Rounds()
    for k in range(args.repeat):
        for topology in ("star", "direct"):
            sample = args.cpu and topology == "direct"
            step = f"{n} followers, round {k + 1}/{args.repeat}: "
            status.update(step + f"framework, {topology}")
            fw, fw_cpu, fw_poses = framework_rate(n, args.ticks, work, args.transport,
                                                  topology, sample)
            # the raw sides, in turns first after the framework (speed drifts)
            sides = ["raw"] + (["method"] if args.method and topology == "direct" else [])
            raw, raw_cpu = 0.0, None
            for side in sides if k % 2 == 0 else sides[::-1]:
                status.update(step + f"{side}, {topology}")
                if side == "raw":
                    raw, raw_cpu, _ = raw_rate(n, args.ticks, args.transport, topology, work,
                                               sample, node_runtime=args.raw_node_runtime)
                    continue
                meth, meth_cpu, poses = raw_rate(n, args.ticks, args.transport, topology,
                                                 work, sample,
                                                 method=column_config(n, args.ticks, work),
                                                 node_runtime=args.raw_node_runtime)
                check_same_poses(n, fw_poses, poses)
                got.methods.append((fw, meth))
                if fw_cpu and meth_cpu:
                    got.method_cpus.append((fw_cpu, meth_cpu))
            got.runs[topology].append((fw, raw))
            if fw_cpu and raw_cpu:
                got.cpus.append((fw_cpu, raw_cpu))
    return got


def add_rows(n: int, got: Rounds, args: argparse.Namespace, tables: Tables) -> dict[str, Any]:
    """The rows of ``n`` followers in every table; the JSON row."""
    fs, rs, star = medians(got.runs["star"])
    fd, rd, direct = medians(got.runs["direct"])
    row: dict[str, Any] = {"n": n, "framework_star": fs, "raw_star": rs,
                           "framework_direct": fd, "raw_direct": rd,
                           "rounds": {t: [list(r) for r in v] for t, v in got.runs.items()}}
    tables.ticks.add_row(str(n), f"{fs:,.0f}", f"{rs:,.0f}", star, f"{fd:,.0f}",
                         f"{rd:,.0f}", direct, f"{fd / fs:.2f}×", f"{rd / rs:.2f}×")
    if args.method:
        _, rm, fw_meth = medians(got.methods)
        row["method_direct"] = rm
        row["rounds"]["method"] = [list(r) for r in got.methods]
        _, _, meth_raw = medians([(meth, raw) for (_, raw), (_, meth)
                                  in zip(got.runs["direct"], got.methods, strict=True)])
        tables.method.add_row(str(n), f"{fd:,.0f}", f"{rd:,.0f}", f"{rm:,.0f}", direct,
                              fw_meth, meth_raw)
        if args.cpu:
            tables.method_cpu.add_row(str(n), *cpu_cells(n, got.method_cpus),
                                      f"{1e3 / fd:.2f} / {1e3 / rm:.2f}")
    if args.cpu:
        tables.cpu.add_row(str(n), *cpu_cells(n, got.cpus), f"{1e3 / fd:.2f} / {1e3 / rd:.2f}")
    return row


def print_exp7(console: Console, work: Path, status: Any) -> None:
    status.update("exp7 end to end")
    rtf_rec, wall_rec = exp7_end_to_end(work, True)
    rtf_norec, wall_norec = exp7_end_to_end(work, False)
    status.update("follower memory")
    rss = follower_rss_mb(work)
    t2 = Table(title="exp7 at --rate max, start-up included; one follower's memory")
    t2.add_column("figure")
    t2.add_column("value", justify="right")
    t2.add_row("real-time factor, with recorder", f"{rtf_rec:.1f} ({wall_rec:.2f} s wall)")
    t2.add_row("real-time factor, --no-record", f"{rtf_norec:.1f} ({wall_norec:.2f} s wall)")
    t2.add_row("follower peak resident memory (VmHWM)", f"{rss:.1f} MB")
    console.print(t2)


def main() -> None:
    args = parse_args()
    if args.raw_low_latency:
        os.environ["RAW_LOW_LATENCY"] = "1"  # the raw script's processes read it
    rows: list[dict[str, Any]] = []
    console = Console()
    if not console.is_terminal:  # a file or a pipe: room for the tables' columns
        console = Console(width=150)
    tables = make_tables(args)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        with console.status("measuring") as status:
            for n in (int(x) for x in args.followers.split(",")):
                rows.append(add_rows(n, measure(n, args, work, status), args, tables))
            console.print(tables.ticks)
            if args.cpu:
                console.print(tables.cpu)
            if args.method:
                console.print(tables.method)
                if args.cpu:
                    console.print(tables.method_cpu)
            if args.json is not None:
                args.json.write_text(json.dumps({"ticks": args.ticks,
                                                 "transport": args.transport,
                                                 "runs": rows}, indent=1))
            if not args.no_exp7:
                print_exp7(console, work, status)


if __name__ == "__main__":
    main()
