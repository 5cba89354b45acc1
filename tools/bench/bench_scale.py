"""At scale: one table of robots against the ways to run them.

    python tools/bench/bench_scale.py [--followers 1,10,100,1000,9999] [--sim-s S]
        [--modes inprocess,mcap,distributed,pools] [--distributed-max 128]
        [--pool-size 64] [--pools-max 1000] [--record]
        [--scenario grid|column] [--cpu] [--json FILE]

For each N, the generated scenario (``--scenario grid``, the default: ``swarm
scenario grid --followers N``, followers scattered, forming up and passing two
pillars; ``column``: followers already in their slots, no obstacle), the whole run
or its first ``--sim-s`` simulated seconds, each way in a process of its own:

- ``inprocess``: in this machine's one process, no log (what ``swarm up
  --in-process --no-record`` runs);
- ``mcap``: the same writing the full MCAP log (``swarm up --in-process``);
- ``distributed``: ``swarm up --rate max``, every follower its own process (with
  ``--record`` the recorder too), up to ``--distributed-max`` followers;
- ``pools``: ``swarm up --rate max --robots-per-process K`` (``--pool-size K``, 64),
  the followers in ceil(N / K) pool processes, up to ``--pools-max`` followers.

Per cell: the real-time factor (simulated s / wall s, start-up included), the
start-up (in-process: from the command's start to the end of its first tick;
distributed: to the first clock, ``result.json``'s ``startup_s``), the memory (in
process: the peak RSS, from the child's rusage; distributed: the PSS of every
process of the run, summed, sampled mid-run: shared pages divided among sharers)
and, for a log, its bytes per tick. Below the table, whether each run converged
and its collisions.

``--cpu``: for the distributed runs, also where the CPU goes: each process's user
+ system time (last sample of /proc/<pid>/stat before it ended), summed by role
(world; the controllers, leader and followers; the recorder; the launcher, which
holds the router) and given per tick: over the whole run, and inside the lockstep
only (start-up and shutdown left out); and each follower's RSS, PSS and USS
(private pages: what one more follower costs), median.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import tomli_w  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from swarm.runner.result import Result, read_result  # noqa: E402
from swarm.runner.scenarios import grid_scenario  # noqa: E402
from tools.bench.scenarios import column_scenario  # noqa: E402


def memory_mb(pid: int) -> tuple[float, float, float] | None:
    """(RSS, PSS, USS) of a process in MB, from smaps_rollup (None if it is gone)."""
    try:
        text = Path(f"/proc/{pid}/smaps_rollup").read_text()
    except OSError:
        return None
    kb = {line.split(":")[0]: int(line.split()[1]) for line in text.splitlines()[1:]
          if line.split()[1].isdigit()}
    uss = kb.get("Private_Clean", 0) + kb.get("Private_Dirty", 0)
    return kb.get("Rss", 0) / 1024, kb.get("Pss", 0) / 1024, uss / 1024


TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float | None:
    """User + system CPU time of a process so far (s; None if it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) * TICK_S


def role(name: str) -> str:
    if name in ("leader",) or name.startswith(("f", "pool")):
        return "controllers"
    return name


def scenario_doc(kind: str, n: int, sim_s: float | None) -> dict[str, Any]:
    """The config document of ``n`` followers (``kind``: grid or column)."""
    doc = grid_scenario(n) if kind == "grid" else column_scenario(n, obstacles=False)
    if sim_s is not None:
        doc["sim"]["max_time_s"] = sim_s
    return doc


def distributed(cfg: Path, record: bool, out: Path, per_process: int = 1) -> dict[str, Any]:
    """``swarm up`` of ``cfg``, every follower its own process (or ``per_process`` a
    pool): result.json's figures, the memory of every process (sampled once they all
    run) and their CPU by role."""
    cmd = [sys.executable, "-m", "swarm.cli", "up", str(cfg), "--out", str(out), "--force",
           "--rate", "max"]
    if per_process > 1:
        cmd += ["--robots-per-process", str(per_process)]
    proc = subprocess.Popen(cmd + ([] if record else ["--no-record"]), cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    launched = spawned = time.monotonic()
    samples: dict[str, tuple[float, float, float]] = {}
    pids: dict[str, int] = {}
    cpu: dict[str, float] = {}
    series: list[tuple[float, dict[str, float]]] = []  # (wall s since launch, cpu by name)
    while proc.poll() is None:
        time.sleep(0.25)
        pids_file = out / "pids.json"
        if not pids and pids_file.exists():
            pids = json.loads(pids_file.read_text())
            spawned = time.monotonic() - launched  # after the launcher's clock started
            time.sleep(1.0)  # let every node reach its loop
            samples = {name: m for name, pid in {**pids, "launcher": proc.pid}.items()
                       if (m := memory_mb(pid)) is not None}
        for name, pid in pids.items():
            if (c := cpu_s(pid)) is not None:
                cpu[name] = c
        series.append((time.monotonic() - launched, dict(cpu)))
    proc.wait()
    result = read_result(out / "result.json")
    followers = [m for name, m in samples.items() if name.startswith(("f", "pool"))]
    med = [statistics.median(m[i] for m in followers) for i in range(3)] if followers else \
        [math.nan] * 3
    mcap = out / "run.mcap"
    return {"startup_s": result.startup_s, "rtf": result.real_time_factor,
            "ticks_per_s": result.lockstep_ticks_per_s, "ticks": result.ticks,
            "memory_mb": sum(m[1] for m in samples.values()) if samples else math.nan,
            "log_bytes": mcap.stat().st_size if record and mcap.exists() else None,
            "rss": med[0], "pss": med[1], "uss": med[2], "cpu": _by_role(cpu),
            "steady_cpu": steady_cpu_of_run(series, result, spawned),
            "processes": len(pids) + 1, "completed": result.completed,
            "collisions": len(result.collisions)}


def in_process(cfg: Path, record: bool, out: Path) -> dict[str, Any]:
    """The in-process run of ``cfg`` in a child process (``--child``): its figures, and
    its peak RSS from its rusage."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", str(cfg),
           "--child-out", str(out)] + (["--record"] if record else [])
    started = time.time()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    stdout = proc.stdout.read() if proc.stdout is not None else ""
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"{cfg.name}: the in-process child exited {proc.returncode}")
    child = json.loads(stdout.strip().splitlines()[-1])
    wall = child["end"] - started
    return {"startup_s": child["first_tick"] - started, "rtf": child["sim_s"] / wall,
            "ticks": child["ticks"], "memory_mb": usage.ru_maxrss / 1024,
            "log_bytes": child.get("log_bytes"), "completed": child["completed"],
            "collisions": child["collisions"], "cpu_s": usage.ru_utime + usage.ru_stime}


def child(cfg: Path, out: Path, record: bool) -> None:
    """The in-process run (``--child``): what ``swarm up --in-process`` runs, with or
    without the log; one JSON line of times (epoch s) and figures."""
    from swarm.config import load_config, to_scenario
    from swarm.logs.writer import Recording, RunLogWriter
    from swarm.runner.inprocess import run_in_process

    config = load_config(cfg)
    sc = to_scenario(config)
    first: list[float] = []

    def progress(_world: object) -> None:
        if not first:
            first.append(time.time())

    if record:
        mcap = out / "run.mcap"
        log = RunLogWriter(mcap)
        try:
            recording = Recording(log, cfg.read_text())
            outcome = run_in_process(
                sc, config.sim.seed, progress=progress, keep_trajectory=False,
                sink=lambda leaf, t, data: recording.record("swarm/bench/" + leaf, data, t))
        finally:
            log.finish()
    else:
        outcome = run_in_process(sc, config.sim.seed, progress=progress,
                                 keep_trajectory=False)
    end = time.time()
    print(json.dumps({"first_tick": first[0] if first else end, "end": end,
                      "sim_s": outcome.sim_time_s, "ticks": outcome.ticks,
                      "completed": outcome.completed,
                      "collisions": len(outcome.world.collisions),
                      "log_bytes": (out / "run.mcap").stat().st_size if record else None}))


def _by_role(cpu: dict[str, float]) -> dict[str, float]:
    by_role: dict[str, float] = {}
    for name, c in cpu.items():
        by_role[role(name)] = by_role.get(role(name), 0.0) + c
    return by_role


#: How long before pids.json the launcher's clock may have started (s): the
#: window's end keeps this far from the last tick.
SPAWN_MARGIN_S = 1.5


def steady_cpu_of_run(series: list[tuple[float, dict[str, float]]], result: Result,
                      spawned: float) -> dict[str, float]:
    """:func:`steady_cpu_per_tick` of a distributed run, from its ``result.json``."""
    startup_s, ticks_per_s = result.startup_s, result.lockstep_ticks_per_s
    if startup_s is None or ticks_per_s is None:
        raise ValueError(f"{result.run_id}: not a distributed run's result")
    return steady_cpu_per_tick(series, spawned, startup_s, result.ticks, ticks_per_s)


def steady_cpu_per_tick(series: list[tuple[float, dict[str, float]]], spawned: float,
                        startup_s: float, ticks: int, ticks_per_s: float,
                        lead_s: float = 0.5,
                        margin_s: float = SPAWN_MARGIN_S) -> dict[str, float]:
    """CPU per tick by role (ms) inside the lockstep only, start-up and shutdown left out.

    ``series``: (s since launch, CPU by process); ``spawned``: when pids.json was seen
    (s since launch). The launcher's clock, from which ``startup_s`` counts, starts
    before it spawns the nodes and writes pids.json, so tick 0 came at most
    ``spawned + startup_s``: the window starts ``lead_s`` after that and ends
    ``margin_s`` before the last tick could have come, the ticks in it taken
    from the lockstep's ticks/s. Only processes seen at both ends are counted;
    empty if the run was too short for a window."""
    tick0 = spawned + startup_s
    start = tick0 + lead_s
    end = tick0 + ticks / ticks_per_s - margin_s
    inside = [(t, c) for t, c in series if start <= t <= end]
    if len(inside) < 2 or inside[-1][0] - inside[0][0] < 1.0:
        return {}
    (t0, c0), (t1, c1) = inside[0], inside[-1]
    ticks = (t1 - t0) * ticks_per_s
    both = c0.keys() & c1.keys()
    a = _by_role({k: c0[k] for k in both})
    b = _by_role({k: c1[k] for k in both})
    return {k: 1e3 * (b[k] - a.get(k, 0.0)) / ticks for k in b}


MODES = ("inprocess", "mcap", "distributed", "pools")
TITLES = {"inprocess": "in-process, no log", "mcap": "in-process, MCAP",
          "distributed": "distributed, 1 a process", "pools": "distributed, pools"}


def cell(mode: str, n: int, doc: dict[str, Any], args: argparse.Namespace,
         tmp: Path) -> dict[str, Any] | None:
    """One run of ``n`` followers in ``mode`` (None: not run)."""
    if (mode == "distributed" and n > args.distributed_max) or \
            (mode == "pools" and n > args.pools_max):
        return None
    cfg = tmp / f"{doc['name']}.toml"
    cfg.write_text(tomli_w.dumps(doc))
    out = tmp / f"{mode}{n}"
    out.mkdir(exist_ok=True)
    if mode == "distributed":
        return distributed(cfg, args.record, out)
    if mode == "pools":
        return distributed(cfg, args.record, out, args.pool_size)
    return in_process(cfg, mode == "mcap", out)


def _figures(r: dict[str, Any] | None, log: bool) -> list[str]:
    if r is None:
        return ["—"] * (4 if log else 3)
    memory = "–" if math.isnan(r["memory_mb"]) else f"{r['memory_mb']:,.0f}"
    out = [f"{r['rtf']:.2f}", f"{r['startup_s']:.2f}", memory]
    if log:
        out.append("—" if r["log_bytes"] is None else f"{r['log_bytes'] / r['ticks']:,.0f}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--followers", default="1,10,100,1000,9999")
    ap.add_argument("--sim-s", type=float, help="simulated s of each run (default: the whole "
                                                "run, to convergence or the config's limit)")
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--distributed-max", type=int, default=128,
                    help="no distributed run above this many followers")
    ap.add_argument("--pool-size", type=int, default=64, help="pools: followers a process")
    ap.add_argument("--pools-max", type=int, default=1000,
                    help="no run in pools above this many followers")
    ap.add_argument("--record", action="store_true", help="distributed: with the recorder")
    ap.add_argument("--scenario", choices=("grid", "column"), default="grid")
    ap.add_argument("--cpu", action="store_true", help="distributed: CPU by role, memory")
    ap.add_argument("--json", type=Path, help="also write the figures here (for the plot)")
    ap.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--child-out", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        child(args.child, args.child_out, args.record)
        return
    modes = [m for m in args.modes.split(",") if m]
    runs: dict[str, dict[int, dict[str, Any] | None]] = {m: {} for m in modes}
    sizes = [int(v) for v in args.followers.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            doc = scenario_doc(args.scenario, n, args.sim_s)
            for mode in modes:
                runs[mode][n] = cell(mode, n, doc, args, Path(tmp))
    print(scale_table(runs, sizes, args))
    print()
    for note in outcome_notes(runs, sizes):
        print(note)
    console = Console()
    for mode in ("distributed", "pools"):
        if args.cpu and mode in runs:
            for table in cpu_tables(runs[mode], args.record, TITLES[mode]):
                console.print(table)
    if args.json is not None:
        dist = [{"n": n, **r} for n, r in runs.get("distributed", {}).items() if r]
        args.json.write_text(json.dumps({"record": args.record, "runs": dist, "table": {
            m: {str(n): r for n, r in by_n.items()} for m, by_n in runs.items()}}, indent=1))


def scale_table(runs: dict[str, dict[int, dict[str, Any] | None]], sizes: list[int],
                args: argparse.Namespace) -> str:
    """The one table, in Markdown (as docs/benchmarks.md keeps it)."""
    length = f"{args.sim_s:g} s simulated" if args.sim_s else "whole runs"
    logged = {m: m == "mcap" or (m == "distributed" and args.record) for m in runs}
    head, rule = ["robots"], ["---:"]
    for mode in runs:
        what = ["RTF", "start-up s", "MB", *(("B/tick",) if logged[mode] else ())]
        head += [f"{TITLES[mode]}: {w}" if k == 0 else w for k, w in enumerate(what)]
        rule += ["---:"] * len(what)
    lines = [f"{args.scenario} scenario, {length}; MB: peak RSS in-process, Σ PSS "
             "distributed", "", "| " + " | ".join(head) + " |", "|" + "|".join(rule) + "|"]
    for n in sizes:
        row = [f"{n + 1:,}"]
        for mode, by_n in runs.items():
            row += _figures(by_n.get(n), logged[mode])
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def outcome_notes(runs: dict[str, dict[int, dict[str, Any] | None]], sizes: list[int]
                  ) -> list[str]:
    notes = []
    for n in sizes:
        told = [f"{TITLES[m]}: {'converged' if r['completed'] else 'not converged'}, "
                f"{r['collisions']} collision(s), {r['ticks']:,} ticks"
                for m, by_n in runs.items() if (r := by_n.get(n)) is not None]
        notes.append(f"{n + 1:,} robots: " + "; ".join(told))
    return notes


def cpu_tables(runs: dict[int, dict[str, Any] | None], record: bool,
               title: str = TITLES["distributed"]) -> list[Table]:
    """The distributed runs' (``title``: which) followers' memory (a pool's, for pools)
    and CPU per tick by role."""
    memory = Table(title=f"{title}: a follower process's memory (median, MB)")
    for col in ("followers", "processes", "ticks/s", "RSS", "PSS", "USS"):
        memory.add_column(col, justify="right")
    cpu_table = Table(title=f"{title}: CPU per tick by role (ms; user + system, whole run)")
    steady_table = Table(title=f"{title}: CPU per tick by role inside the lockstep (ms; "
                               "start-up and shutdown left out)")
    roles = ("world", "controllers", "recorder", "launcher", "planner")
    for col in ("followers", *roles, "total", "wall"):
        cpu_table.add_column(col, justify="right")
        steady_table.add_column(col, justify="right")
    for n, r in runs.items():
        if r is None:
            continue
        memory.add_row(str(n), str(r["processes"]), f"{r['ticks_per_s']:.1f}",
                       f"{r['rss']:.1f}", f"{r['pss']:.1f}", f"{r['uss']:.1f}")
        wall = f"{1e3 / r['ticks_per_s']:.2f}"
        per_tick = {k: 1e3 * v / max(r["ticks"], 1) for k, v in r["cpu"].items()}
        for table, figures in ((cpu_table, per_tick), (steady_table, r["steady_cpu"])):
            if {"world", "controllers"} <= figures.keys():
                table.add_row(str(n), *(f"{figures.get(k, 0.0):.2f}" for k in roles),
                              f"{sum(figures.values()):.2f}", wall)
            else:  # the nodes ended before the bench read their CPU, or no window
                table.add_row(str(n), "run too short", *("–" for _ in roles[1:]), "–",
                              wall)
    return [memory, cpu_table, steady_table]


if __name__ == "__main__":
    main()
