"""Distributed at scale: start-up, real-time factor and memory per follower process.

    python tools/bench/bench_scale.py [--followers 16,64,128,1000:64] [--sim-s 20] [--record]

For each N (``N:K``: the followers in pools of K, ``swarm up --robots-per-process
K``), the column scenario (leader + N followers already in their slots; the run
ends at ``--sim-s`` simulated seconds), run as ``swarm up --rate max``: every
follower its own process, or every pool. Prints start-up to tick 0 (s), the
real-time factor (simulated s / wall s, start-up included) and lockstep ticks/s
from result.json, and, sampled mid-run from /proc/<pid>/smaps_rollup of every
follower (or pool) process, its RSS, PSS (shared pages divided among the sharers)
and USS (private pages only: what one more follower, or pool, costs), median over
those processes, in MB. And where the CPU goes: each process's user + system time
(last sample of /proc/<pid>/stat before it ended), summed by role (world; the
controllers, leader and followers or pools; the recorder; the launcher, which
holds the router) and given per tick: over the whole run, and inside the lockstep
only (start-up and shutdown left out).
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

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import tomli_w  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from swarm.runner.result import Result, read_result  # noqa: E402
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
    if name in ("leader",) or is_follower_process(name):
        return "controllers"
    return name


def is_follower_process(name: str) -> bool:
    """A follower's process (``f1``, ...) or a pool's (``pool1``, ...)."""
    return name.startswith(("f", "pool"))


def parse_sizes(text: str) -> list[tuple[int, int]]:
    """``--followers``: ``N`` or ``N:K`` (N followers in pools of K), comma-separated."""
    sizes = []
    for item in text.split(","):
        n, _, k = item.partition(":")
        sizes.append((int(n), int(k or 1)))
    return sizes


def one(n: int, sim_s: float, record: bool, tmp: Path, per_process: int = 1) -> dict:
    doc = column_scenario(n, obstacles=False)
    doc["sim"]["max_time_s"] = sim_s
    cfg = tmp / f"column{n}.toml"
    cfg.write_text(tomli_w.dumps(doc))
    out = tmp / f"run{n}-{per_process}"
    cmd = [sys.executable, "-m", "swarm.cli", "up", str(cfg), "--out", str(out), "--force",
           "--robots-per-process", str(per_process)]
    proc = subprocess.Popen(cmd + ([] if record else ["--no-record"]), cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    launched = spawned = time.monotonic()
    samples: list[tuple[float, float, float]] = []
    pids: dict[str, int] = {}
    cpu: dict[str, float] = {}
    series: list[tuple[float, dict[str, float]]] = []  # (wall s since launch, cpu by name)
    while proc.poll() is None:
        time.sleep(0.25)
        pids_file = out / "pids.json"
        if not pids and pids_file.exists():
            pids = json.loads(pids_file.read_text())
            spawned = time.monotonic() - launched  # after the launcher's clock started
            time.sleep(1.0)  # let every follower reach its loop
            samples = [m for name, pid in pids.items() if is_follower_process(name)
                       if (m := memory_mb(pid)) is not None]
        for name, pid in pids.items():
            if (c := cpu_s(pid)) is not None:
                cpu[name] = c
        series.append((time.monotonic() - launched, dict(cpu)))
    proc.wait()
    result = read_result(out / "result.json")
    by_role = _by_role(cpu)
    steady = steady_cpu_per_tick(series, result, spawned)
    med = [statistics.median(s[i] for s in samples) for i in range(3)] if samples else \
        [float("nan")] * 3
    return {"n": n, "per_process": per_process, "startup_s": result.startup_s,
            "rtf": result.real_time_factor,
            "ticks_per_s": result.lockstep_ticks_per_s, "rss": med[0], "pss": med[1],
            "uss": med[2], "ticks": result.ticks, "cpu": by_role, "steady_cpu": steady}


def _by_role(cpu: dict[str, float]) -> dict[str, float]:
    by_role: dict[str, float] = {}
    for name, c in cpu.items():
        by_role[role(name)] = by_role.get(role(name), 0.0) + c
    return by_role


#: How long before pids.json the launcher's clock may have started (s): the
#: window's end keeps this far from the last tick.
SPAWN_MARGIN_S = 1.5


def steady_cpu_per_tick(series: list[tuple[float, dict[str, float]]], result: Result,
                        spawned: float, lead_s: float = 0.5,
                        margin_s: float = SPAWN_MARGIN_S) -> dict[str, float]:
    """CPU per tick by role (ms) inside the lockstep only, start-up and shutdown left out.

    ``series``: (s since launch, CPU by process); ``spawned``: when pids.json was seen
    (s since launch). The launcher's clock, from which ``startup_s`` counts, starts
    before it spawns the nodes and writes pids.json, so tick 0 came at most
    ``spawned + startup_s``: the window starts ``lead_s`` after that and ends
    ``margin_s`` before the last tick could have come, the ticks in it taken
    from the lockstep's ticks/s. Only processes seen at both ends are counted;
    empty if the run was too short for a window."""
    startup_s, ticks_per_s = result.startup_s, result.lockstep_ticks_per_s
    if startup_s is None or ticks_per_s is None:
        raise ValueError(f"{result.run_id}: not a distributed run's result")
    tick0 = spawned + startup_s
    start = tick0 + lead_s
    end = tick0 + result.ticks / ticks_per_s - margin_s
    inside = [(t, c) for t, c in series if start <= t <= end]
    if len(inside) < 2 or inside[-1][0] - inside[0][0] < 1.0:
        return {}
    (t0, c0), (t1, c1) = inside[0], inside[-1]
    ticks = (t1 - t0) * ticks_per_s
    both = c0.keys() & c1.keys()
    a = _by_role({k: c0[k] for k in both})
    b = _by_role({k: c1[k] for k in both})
    return {k: 1e3 * (b[k] - a.get(k, 0.0)) / ticks for k in b}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--followers", default="16,64,128",
                    help="sizes, comma-separated: N (every follower its own process) or "
                         "N:K (in pools of K: --robots-per-process K)")
    ap.add_argument("--sim-s", type=float, default=20.0)
    ap.add_argument("--record", action="store_true", help="with the recorder")
    ap.add_argument("--json", type=Path, help="also write the figures here (for the plot)")
    args = ap.parse_args()
    rows = []
    table = Table(title=f"distributed, column scenario, --rate max, "
                        f"{'with' if args.record else 'without'} the recorder")
    for col in ("followers", "per process", "processes", "start-up s", "RTF", "ticks/s",
                "RSS MB", "PSS MB", "USS MB"):
        table.add_column(col, justify="right")
    cpu_table = Table(title="CPU per tick by role (ms; user + system, whole run)")
    steady_table = Table(title="CPU per tick by role inside the lockstep (ms; start-up "
                               "and shutdown left out)")
    roles = ("world", "controllers", "recorder", "launcher", "planner")
    for col in ("followers", *roles, "total", "wall"):
        cpu_table.add_column(col, justify="right")
        steady_table.add_column(col, justify="right")
    with tempfile.TemporaryDirectory() as tmp:
        for n, per_process in parse_sizes(args.followers):
            r = one(n, args.sim_s, args.record, Path(tmp), per_process)
            rows.append(r)
            table.add_row(str(n), str(per_process),
                          str(math.ceil(n / per_process) + 3 + args.record),
                          f"{r['startup_s']:.2f}",
                          f"{r['rtf']:.2f}", f"{r['ticks_per_s']:.1f}", f"{r['rss']:.1f}",
                          f"{r['pss']:.1f}", f"{r['uss']:.1f}")
            label = str(n) if per_process == 1 else f"{n} ({per_process}/process)"
            per_tick = {c: 1e3 * v / max(r["ticks"], 1) for c, v in r["cpu"].items()}
            if {"world", "controllers"} <= per_tick.keys():
                cpu_table.add_row(label, *(f"{per_tick.get(k, 0.0):.2f}" for k in roles),
                                  f"{sum(per_tick.values()):.2f}",
                                  f"{1e3 / r['ticks_per_s']:.2f}")
            else:  # the nodes ended before the bench first read their CPU
                cpu_table.add_row(label, *("run too short" if k == "world" else "–"
                                            for k in roles), "–",
                                  f"{1e3 / r['ticks_per_s']:.2f}")
            st = r["steady_cpu"]
            if st:
                steady_table.add_row(label, *(f"{st.get(k, 0.0):.2f}" for k in roles),
                                     f"{sum(st.values()):.2f}",
                                     f"{1e3 / r['ticks_per_s']:.2f}")
            else:  # a run too short for a window inside its lockstep: nothing measured
                steady_table.add_row(label, *("run too short" if k == "world" else "–"
                                               for k in roles), "–",
                                     f"{1e3 / r['ticks_per_s']:.2f}")
    Console().print(table)
    Console().print(cpu_table)
    Console().print(steady_table)
    if args.json is not None:
        args.json.write_text(json.dumps({"record": args.record, "runs": rows}, indent=1))


if __name__ == "__main__":
    main()
