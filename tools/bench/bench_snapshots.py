"""What the snapshots cost: a run with them against the same run without, alternated.

    python tools/bench/bench_snapshots.py [--config configs/exp7.toml] [--pairs 5]
        [--set KEY=VALUE ...] [--in-process] [--out DIR]

Each pair runs ``swarm up CONFIG`` twice, in turns first: with the config's
``[log] snapshot_every_s`` (5 s by default) and with ``--set log.snapshot_every_s=0``
(no snapshot). Both logs must hold the same poses bit for bit (checked every pair:
a snapshot changes nothing of a run). Prints, per variant, the median real-time
factor (distributed: result.json's, start-up included; in-process: simulated s /
wall s of the run) and ticks/s of the lockstep, the per-pair ratio (with / without)
with its range, and what the snapshots add to the log: bytes per snapshot (world's
parts and every controller's, the messages' payloads) and the share of the file.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from swarm.logs.reader import iter_messages  # noqa: E402


def run(config: str, sets: list[str], out: Path, snapshots: bool, in_process: bool) -> dict:
    """One ``swarm up``; its result.json, and what its log holds."""
    argv = [sys.executable, "-m", "swarm.cli", "up", config, "--out", str(out), "--force"]
    argv += ["--in-process"] if in_process else []
    for s in [*sets, *([] if snapshots else ["log.snapshot_every_s=0"])]:
        argv += ["--set", s]
    done = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT)
    if done.returncode not in (0, 1):
        raise SystemExit(f"bench_snapshots: {' '.join(argv)}: {done.stderr.strip()}")
    result = json.loads((out / "result.json").read_text())
    state_bytes, ticks, clocks = 0, set(), []
    for m in iter_messages(out / "run.mcap"):
        if "/state/" in m.topic:
            state_bytes += len(m.data)
            if m.topic.endswith("/state/world"):
                ticks.add(m.log_time_ns)
        elif m.topic.endswith("/clock"):
            clocks.append(m.data)
    rtf = result.get("real_time_factor") or result["sim_time_s"] / result["wall_time_s"]
    tps = result.get("lockstep_ticks_per_s") or result["ticks"] / result["wall_time_s"]
    return {"rtf": rtf, "tps": tps, "state_bytes": state_bytes, "snapshots": len(ticks),
            "file_bytes": (out / "run.mcap").stat().st_size, "clocks": clocks}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(ROOT / "configs" / "exp7.toml"))
    parser.add_argument("--pairs", type=int, default=5)
    parser.add_argument("--set", action="append", default=[], dest="sets")
    parser.add_argument("--in-process", action="store_true")
    parser.add_argument("--out", help="keep the runs here (default: a temporary folder)")
    args = parser.parse_args()
    rows: dict[bool, list[dict]] = {True: [], False: []}
    ratios: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(args.out or tmp)
        for k in range(args.pairs):
            pair = {}
            for snapshots in ((True, False) if k % 2 == 0 else (False, True)):
                pair[snapshots] = run(args.config, args.sets, base / f"{k}-{snapshots}",
                                      snapshots, args.in_process)
                rows[snapshots].append(pair[snapshots])
            if pair[True]["clocks"] != pair[False]["clocks"]:
                raise SystemExit("bench_snapshots: the runs' poses differ: a snapshot "
                                 "changed the run")
            ratios.append(pair[True]["rtf"] / pair[False]["rtf"])
    table = Table(title=f"snapshots, {Path(args.config).name} {' '.join(args.sets)} "
                        f"({'in-process' if args.in_process else 'distributed'}, "
                        f"{args.pairs} pairs alternated)")
    for col in ("variant", "median RTF", "median ticks/s", "log MB", "snapshots",
                "bytes / snapshot", "share of the log"):
        table.add_column(col)
    for snapshots, label in ((True, "with"), (False, "without")):
        r = rows[snapshots]
        per = r[0]["state_bytes"] / r[0]["snapshots"] if r[0]["snapshots"] else 0
        table.add_row(label, f"{statistics.median(x['rtf'] for x in r):.1f}",
                      f"{statistics.median(x['tps'] for x in r):.0f}",
                      f"{r[0]['file_bytes'] / 1e6:.2f}", str(r[0]["snapshots"]),
                      f"{per:,.0f}", f"{r[0]['state_bytes'] / r[0]['file_bytes']:.1%}")
    console = Console()
    console.print(table)
    console.print(f"RTF with / without, per pair: median {statistics.median(ratios):.3f} "
                  f"(range {min(ratios):.3f}-{max(ratios):.3f})")


if __name__ == "__main__":
    main()
