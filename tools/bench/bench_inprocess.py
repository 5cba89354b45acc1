"""In-process at scale: ticks/s and real-time factor with and without the MCAP log.

    python tools/bench/bench_inprocess.py [--followers 16,64,256,1000] [--sim-s 5]

For each N, the generated grid scenario (``swarm scenario grid --followers N``:
followers start scattered and must form up and pass two pillars), run in this
process for ``--sim-s`` simulated seconds, twice in the same run: without a log
(what ``swarm up --in-process --no-record`` does) and with the full MCAP (every
bus message and its Foxglove channels, as ``swarm up --in-process`` writes it).
Prints ticks/s, the real-time factor, the cost of the log (wall with / without)
and the log's size per tick.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import tomli_w  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from swarm.config import parse_config, to_scenario  # noqa: E402
from swarm.logs.writer import Recording, RunLogWriter  # noqa: E402
from swarm.model.scenario import Scenario  # noqa: E402
from swarm.runner.inprocess import run_in_process  # noqa: E402
from swarm.runner.scenarios import grid_scenario  # noqa: E402


def scenario(n: int, sim_s: float) -> tuple[Scenario, str]:
    doc = grid_scenario(n)
    sc = to_scenario(parse_config(doc))
    return dataclasses.replace(sc, max_time_s=sim_s), tomli_w.dumps(doc)


def plain(sc: Scenario) -> tuple[float, int]:
    """(wall s, ticks) of a run without a log."""
    t0 = time.perf_counter()
    out = run_in_process(sc, 0, keep_trajectory=False)
    return time.perf_counter() - t0, out.ticks


def recorded(sc: Scenario, text: str, path: Path) -> tuple[float, int]:
    """(wall s, ticks) of a run writing the full MCAP to ``path``."""
    t0 = time.perf_counter()
    log = RunLogWriter(path)
    try:
        recording = Recording(log, text)
        out = run_in_process(sc, 0, keep_trajectory=False,
                             sink=lambda leaf, t, data: recording.record("swarm/bench/" + leaf,
                                                                          data, t))
    finally:
        log.finish()
    return time.perf_counter() - t0, out.ticks


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--followers", default="16,64,256,1000")
    ap.add_argument("--sim-s", type=float, default=5.0)
    ap.add_argument("--json", type=Path, help="also write the figures here (for the plot)")
    args = ap.parse_args()
    rows = []
    table = Table(title=f"in-process, grid scenario, {args.sim_s:g} s simulated "
                        "(both ways in the same run)")
    for col in ("followers", "ticks/s no log", "RTF no log", "ticks/s with MCAP",
                "RTF with MCAP", "log cost", "MCAP KB/tick"):
        table.add_column(col, justify="right")
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(v) for v in args.followers.split(",")):
            sc, text = scenario(n, args.sim_s)
            wall_a, ticks = plain(sc)
            mcap = Path(tmp) / f"grid{n}.mcap"
            wall_b, _ = recorded(sc, text, mcap)
            sim = ticks * sc.dt_s
            rows.append({"n": n, "ticks": ticks, "wall_s": wall_a, "wall_recorded_s": wall_b,
                         "mcap_bytes": mcap.stat().st_size})
            table.add_row(str(n), f"{ticks / wall_a:.1f}", f"{sim / wall_a:.2f}",
                          f"{ticks / wall_b:.1f}", f"{sim / wall_b:.2f}",
                          f"{wall_b / wall_a:.2f}×", f"{mcap.stat().st_size / ticks / 1e3:.1f}")
    Console().print(table)
    if args.json is not None:
        args.json.write_text(json.dumps({"sim_s": args.sim_s, "runs": rows}, indent=1))


if __name__ == "__main__":
    main()
