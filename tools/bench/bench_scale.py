"""Distributed at scale: start-up, real-time factor and memory per follower process.

    python tools/bench/bench_scale.py [--followers 16,64,128] [--sim-s 20] [--record]

For each N, the column scenario (leader + N followers already in their slots; the
run ends at ``--sim-s`` simulated seconds), run as ``swarm up --rate max``: every
follower its own process. Prints start-up to tick 0 (s), the real-time factor
(simulated s / wall s, start-up included) and lockstep ticks/s from result.json,
and, sampled mid-run from /proc/<pid>/smaps_rollup of every follower process, its
RSS, PSS (shared pages divided among the sharers) and USS (private pages only:
what one more follower costs), median over the followers, in MB.
"""

from __future__ import annotations

import argparse
import json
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


def one(n: int, sim_s: float, record: bool, tmp: Path) -> dict:
    doc = column_scenario(n, obstacles=False)
    doc["sim"]["max_time_s"] = sim_s
    cfg = tmp / f"column{n}.toml"
    cfg.write_text(tomli_w.dumps(doc))
    out = tmp / f"run{n}"
    cmd = [sys.executable, "-m", "swarm.cli", "up", str(cfg), "--out", str(out), "--force"]
    proc = subprocess.Popen(cmd + ([] if record else ["--no-record"]), cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    samples: list[tuple[float, float, float]] = []
    while proc.poll() is None:
        time.sleep(0.5)
        pids_file = out / "pids.json"
        if samples or not pids_file.exists():
            continue
        pids = json.loads(pids_file.read_text())
        time.sleep(1.0)  # let every follower reach its loop
        samples = [m for name, pid in pids.items() if name.startswith("f")
                   if (m := memory_mb(pid)) is not None]
    proc.wait()
    result = json.loads((out / "result.json").read_text())
    med = [statistics.median(s[i] for s in samples) for i in range(3)] if samples else \
        [float("nan")] * 3
    return {"n": n, "startup_s": result["startup_s"], "rtf": result["real_time_factor"],
            "ticks_per_s": result["lockstep_ticks_per_s"], "rss": med[0], "pss": med[1],
            "uss": med[2]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--followers", default="16,64,128")
    ap.add_argument("--sim-s", type=float, default=20.0)
    ap.add_argument("--record", action="store_true", help="with the recorder")
    args = ap.parse_args()
    table = Table(title=f"distributed, column scenario, --rate max, "
                        f"{'with' if args.record else 'without'} the recorder")
    for col in ("followers", "processes", "start-up s", "RTF", "ticks/s", "RSS MB",
                "PSS MB", "USS MB"):
        table.add_column(col, justify="right")
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(v) for v in args.followers.split(",")):
            r = one(n, args.sim_s, args.record, Path(tmp))
            table.add_row(str(n), str(n + 3 + args.record), f"{r['startup_s']:.2f}",
                          f"{r['rtf']:.2f}", f"{r['ticks_per_s']:.1f}", f"{r['rss']:.1f}",
                          f"{r['pss']:.1f}", f"{r['uss']:.1f}")
    Console().print(table)


if __name__ == "__main__":
    main()
