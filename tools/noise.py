"""Regenerate docs/noise.md: exp7 under pose noise, the method as printed and ours.

    python tools/noise.py [--seeds 3] [--jobs 2]

Runs two ``swarm sweep``s of exp7 (in-process, no network faults) over the σ of
the noise on the positions the controllers see, one per preset, and writes the
table of both and their figures.
"""

from __future__ import annotations

import argparse
import csv
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SIGMAS = "0,0.005,0.01,0.02,0.05,0.1"


def sweep(preset: str, out: Path, seeds: int, jobs: int) -> list[dict]:
    subprocess.run([sys.executable, "-m", "swarm.cli", "sweep", "configs/exp7.toml",
                    "--latency", "0", "--dropout", "0", "--pose-noise", SIGMAS, "--seeds",
                    str(seeds), "--jobs", str(jobs), "--in-process", "--preset", preset,
                    "--out", str(out)], cwd=ROOT, check=False, stdout=subprocess.DEVNULL)
    with open(out / "summary.csv") as fh:
        return list(csv.DictReader(fh))


def cell(s: dict) -> str:
    runs, done, formed = int(s["runs"]), int(s["completed"]), int(s["formed"])
    collisions = int(s["collisions"])
    text = f"{done}/{runs} stop rule, {formed}/{runs} formed"
    if formed:
        text += f" (by {float(s['max_time_to_formation_s']):.1f} s)"
    text += f", worst final error {float(s['max_distance_error_m']):.3f} m"
    return text + (f", **{collisions} collisions**" if collisions else "")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    figures = ROOT / "docs" / "figures"
    rows: dict[str, list[dict]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for preset in ("swarm", "paper"):
            rows[preset] = sweep(preset, Path(tmp) / preset, args.seeds, args.jobs)
            shutil.copy(Path(tmp) / preset / "sweep.png", figures / f"noise-exp7-{preset}.png")
    lines = [
        "# Robot-level noise: where the method stops converging", "",
        "Regenerate with `python tools/noise.py` (two `swarm sweep`s of exp7, in-process, "
        f"{args.seeds} seeds per point, no network faults). The controllers see every "
        "robot's position with Gaussian noise of σ (`--pose-noise`, `[noise]`, drawn per "
        "seed, observer, tick and robot: reproducible bit for bit, distributed or "
        "in-process); world, the stop rule and the metrics use the true poses.", "",
        "Each cell, over the seeds: how many runs met the stop rule (leader within 0.01 m "
        "and 0.01 rad of its goal, followers within 0.01 m of their slots, all at once), "
        "how many *formed* (every robot's error within 5 cm and 0.05 rad from some time "
        "on, to the end of the run), the latest such time, the worst final follower "
        "distance error, and the collisions (contacts begun) if any.", "",
        "| σ m | ours (`preset = \"swarm\"`) | as printed (`--preset paper`) |",
        "|---:|---|---|"]
    for ours, paper in zip(rows["swarm"], rows["paper"], strict=True):
        lines.append(f"| {float(ours['pose_noise_m']):g} | {cell(ours)} | {cell(paper)} |")
    lines += ["", "Read from the table: the stop rule's 1 cm is a tolerance, not a result, and "
              "noise of the same size makes it unreachable (a robot cannot hold a pose closer "
              "than it can see it); whether the formation *forms* is the measure that "
              "survives noise, and the final error then is of the order of σ. As printed, "
              "the leader applies eq. (12) until it sees itself within 1 cm and 0.01 rad of "
              "its goal; with σ of a few mm it never does, near ρ ≈ 0 the angle α to its "
              "goal point is mostly noise, so it keeps turning, and every slot, which turns "
              "with the leader's heading, swings its followers round and into each other "
              "(the collisions). Ours latches: once on the goal position the leader only "
              "turns in place onto the goal heading, then holds "
              "(`swarm/model/gotopose.py`); before that latch existed ours failed the same "
              "way at σ = 5 mm. The figures: worst final error, completion time and "
              "collisions against σ.", "",
              "![ours under pose noise](figures/noise-exp7-swarm.png)", "",
              "![as printed under pose noise](figures/noise-exp7-paper.png)", ""]
    (ROOT / "docs" / "noise.md").write_text("\n".join(lines))
    print(f"wrote {ROOT / 'docs' / 'noise.md'}")


if __name__ == "__main__":
    main()
