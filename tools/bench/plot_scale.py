"""The figure of cost per tick against the number of followers, from the benches' JSON.

    python tools/bench/bench_scale.py --record --json scale.json
    python tools/bench/bench_inprocess.py --json inprocess.json
    python tools/bench/bench_bus.py --followers 1,4,16,64,128,256 --no-exp7 --json bus.json
    python tools/bench/plot_scale.py scale.json inprocess.json --bus bus.json \
        -o docs/figures/cost-per-tick.png

Wall milliseconds per tick (log-log): distributed (every follower its own
process, with the recorder), in-process without and with the MCAP log; with
``--bus``, also the distributed run without the recorder and the raw zenoh script
at the same N, from one bench_bus run (the direct links); the lines of real time
(dt = 50 ms) and of twice real time.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

DT_MS = 50.0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scale", type=Path, help="bench_scale.py --json output")
    ap.add_argument("inprocess", type=Path, help="bench_inprocess.py --json output")
    ap.add_argument("--bus", type=Path, help="bench_bus.py --json output (optional)")
    ap.add_argument("-o", "--out", type=Path, default=Path("cost-per-tick.png"))
    args = ap.parse_args()
    scale = json.loads(args.scale.read_text())
    inproc = json.loads(args.inprocess.read_text())
    fig, ax = plt.subplots(figsize=(7, 5.2))
    runs = scale["runs"]
    ax.plot([r["n"] for r in runs], [1e3 / r["ticks_per_s"] for r in runs], "o-",
            label="distributed, a process per follower"
                  + (", with recorder" if scale["record"] else ""))
    rows = inproc["runs"]
    ax.plot([r["n"] for r in rows], [1e3 * r["wall_s"] / r["ticks"] for r in rows], "s-",
            label="in-process, no log")
    ax.plot([r["n"] for r in rows], [1e3 * r["wall_recorded_s"] / r["ticks"] for r in rows],
            "s--", label="in-process, full MCAP log")
    if args.bus is not None:
        bus_doc = json.loads(args.bus.read_text())
        bus = bus_doc["runs"]
        ax.plot([r["n"] for r in bus], [1e3 / r["framework_direct"] for r in bus], "^-",
                label="distributed, no recorder (bench_bus: obstacles, "
                      f"{bus_doc['ticks']} ticks)")
        ax.plot([r["n"] for r in bus], [1e3 / r["raw_direct"] for r in bus], "v:",
                label="raw zenoh script, same N and message pattern (bench_bus)")
    ax.axhline(DT_MS, color="grey", lw=0.8, ls=":")
    on_axis = ax.get_yaxis_transform()  # x in axes fraction, y in data
    ax.text(0.01, DT_MS * 1.08, "real time (dt = 50 ms)", color="grey", fontsize=8,
            transform=on_axis)
    ax.axhline(DT_MS / 2, color="grey", lw=0.8, ls="-.")
    ax.text(0.01, DT_MS / 2 * 0.78, "2 × real time", color="grey", fontsize=8,
            transform=on_axis)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("followers")
    ax.set_ylabel("wall time per tick (ms)")
    ax.set_title("Cost of a tick against the swarm's size (2 cores)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
