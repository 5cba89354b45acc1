"""The followers' laws compared on the paper's seven experiments, measured.

    python tools/compare_laws.py [--seeds 1] [--jobs 2]

Runs ``swarm.sweep`` (in-process) over every experiment: the laws (apf, apf as the
paper prints it, l–φ, consensus) × four conditions (clean; latency 0.1 s with a
uniform jitter of ±0.02 s; dropout 0.2; pose noise σ = 1 cm), and writes the section
"The followers' laws compared" of ``docs/results.md`` (between its markers; the rest
of the page is ``tools/results.py``'s and is kept) and ``docs/figures/laws.png``.
``--experiments`` and ``--conditions`` run a slice (the smoke test's); ``--doc`` and
``--figure`` write elsewhere.
"""

from __future__ import annotations

import argparse
import datetime
import math
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from statistics import mean
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import swarm  # noqa: E402

BEGIN = "<!-- compare_laws: begin (python tools/compare_laws.py writes this section) -->"
END = "<!-- compare_laws: end -->"

#: The laws: (label, law, preset).
VARIANTS = (("apf", "apf", "swarm"), ("apf as printed", "apf", "paper"),
            ("l–φ", "lphi", "swarm"), ("consensus", "consensus", "swarm"))
#: The conditions: (name, label, (latency s, jitter s, dropout, pose noise σ m)).
CONDITIONS = (("clean", "clean", (0.0, 0.0, 0.0, 0.0)),
              ("latency", "latency 0.1 s ± 0.02 s", (0.1, 0.02, 0.0, 0.0)),
              ("dropout", "dropout 0.2", (0.0, 0.0, 0.2, 0.0)),
              ("noise", "pose noise 1 cm", (0.0, 0.0, 0.0, 0.01)))
EXPERIMENTS = tuple(f"exp{i}" for i in range(1, 8))

#: What the full table shows, written from the run its section names (a slice gets the
#: counted lines only). Rerun, read and rewrite this when a law changes.
READING: tuple[str, ...] = (
    "**Read from the table** (the run named above: 5 seeds a cell; a cell's first "
    "contact is that of its first run that had one):",
    "",
    "- **apf (ours) is the only law that succeeds everywhere**: 140 runs of 140. Under "
    "1 cm of pose noise it forms in every run, as fast as clean (within 1 s), its worst "
    "final error 0.9–1.3 cm, of the order of σ, and it never meets the 1 cm stop rule "
    "(0 of 35), as docs/noise.md found on exp7. Latency costs it separation, not "
    "success: on exp7 its closest two robots come to 0.52 m instead of 0.80 m.",
    "- **As printed**, the method holds clean, and under dropout but for exp5 (a "
    "collision in every seed, the first f1–f3 at 31.5 s). Late information breaks it: "
    "under latency ± jitter it collides in exp4 and exp6 in every seed (the first a "
    "follower into a cell at 26.5 s), in exp3 in 4 of 5 and in exp7 in 2 of 5. "
    "Under pose noise it fails every run of every experiment: in exp2–exp7 with "
    "contacts from ≈ 30 s on (leader–follower among them), in exp1 (one follower) "
    "without one, but it never forms; the printed leader turns on noise near its goal "
    "and swings the slots round (docs/noise.md).",
    "- **l–φ and consensus** carry far less distance error on the way than the apf "
    "(clean follower IAE 3–19 m·s against 15–25) and form as soon, clean and under "
    "dropout. Under latency ± jitter consensus collides in every seed of exp3 (the "
    "first f1–f2 at 6.2 s; it still converges) and of exp7 (the first f4 into a cell at "
    "27.5 s; it never forms, worst final error 3.6 m), l–φ in exp6 in 1 seed of 5 "
    "(f3–f4 at 3.9 s). **Under pose noise neither ever forms** (0 of 70, worst final "
    "errors 0.24–0.38 m, no collision): both differentiate the reference's observed "
    "pose for their feedforward, 1 cm of noise over one 0.05 s tick is ≈ 0.3 m/s of "
    "noise on that velocity, so the slot never looks slower than `dock_speed_mps` "
    "(0.05 m/s) and the follower never docks. With `feedforward = false` they form "
    "under the same noise (`swarm up configs/exp7.toml --in-process --law lphi "
    "--pose-noise 0.01 --set laws.params.lphi.feedforward=false`: formed at 42.8 s, "
    "worst final error 2.6 mm; exp1 at 40.2 s; consensus the same), one seed each, "
    "outside the table: the laws' defaults are left as they are.",
)


@dataclass(frozen=True)
class Cell:
    """One law under one condition on one experiment, over the seeds."""

    runs: int
    ok: int            # formed (the 5 cm / 0.05 rad band, kept to the end), no collision
    stop_rule: int     # met the stop rule (1 cm, and the headings) before the limit
    collisions: int
    first_collision: str        # the first run's first contact that had one ("": none)
    time_to_formation_s: float  # mean over the runs that were ok (nan: none)
    follower_iae_m_s: float     # mean over the runs
    min_separation_m: float     # min over the runs
    worst_error_m: float        # the worst final follower distance error over the runs


def ok(row: dict[str, Any]) -> bool:
    """A run that formed and kept formation to the end, with no collision, none parked."""
    return math.isfinite(row["time_to_formation_s"]) and not row["collisions"] \
        and not row["parked"]


def cell_of(rows: Sequence[dict[str, Any]]) -> Cell:
    good = [r for r in rows if ok(r)]
    return Cell(len(rows), len(good), sum(r["completed"] for r in rows),
                sum(r["collisions"] for r in rows),
                next((r["first_collision"] for r in rows if r["first_collision"]), ""),
                mean(r["time_to_formation_s"] for r in good) if good else math.nan,
                mean(r["follower_iae_m_s"] for r in rows),
                min(r["min_separation_m"] for r in rows),
                max(r["max_distance_error_m"] for r in rows))


def measure(experiments: Sequence[str], conditions: Sequence[tuple[str, str, tuple]],
            seeds: int, jobs: int, runs: list[dict[str, Any]] | None = None
            ) -> dict[tuple[str, str, str], Cell]:
    """(experiment, law label, condition name) -> its cell: one sweep per experiment
    (every run's row into ``runs``, if given)."""
    cells = {}
    for exp in experiments:
        t0 = time.perf_counter()
        table = swarm.sweep(ROOT / "configs" / f"{exp}.toml", {
            ("law", "preset"): [(law, preset) for _label, law, preset in VARIANTS],
            ("latency", "jitter", "dropout", "pose_noise"): [c[2] for c in conditions],
        }, seeds=seeds, jobs=jobs)
        if runs is not None:
            runs += [{"experiment": exp, **r} for r in table.rows]
        for label, law, preset in VARIANTS:
            for name, _text, values in conditions:
                rows = [r for r in table.rows if (r["law"], r["preset"]) == (law, preset)
                        and (r["latency_s"], r["jitter_s"], r["dropout"],
                             r["pose_noise_m"]) == values]
                cells[(exp, label, name)] = cell_of(rows)
        print(f"{exp}: {len(table.rows)} runs in {time.perf_counter() - t0:.0f} s",
              flush=True)
    return cells


def overview_cell(c: Cell) -> str:
    """✓ and the time to formation, or ✗ and why."""
    count = "" if c.runs == 1 else f" {c.ok}/{c.runs}"
    if c.ok == c.runs:
        return f"✓{count} {c.time_to_formation_s:.1f} s"
    why = f"collision {c.first_collision}" if c.collisions else "not formed"
    return f"**✗**{count} {why}"


def _num(x: float, fmt: str) -> str:
    return "—" if not math.isfinite(x) else format(x, fmt)


def command(experiments: Sequence[str], conditions: Sequence[tuple[str, str, tuple]],
            seeds: int, jobs: int) -> str:
    """The command line that makes this section (a slice says so)."""
    cmd = f"python tools/compare_laws.py --seeds {seeds} --jobs {jobs}"
    if tuple(experiments) != EXPERIMENTS:
        cmd += f" --experiments {','.join(experiments)}"
    if len(conditions) != len(CONDITIONS):
        cmd += f" --conditions {','.join(c[0] for c in conditions)}"
    return cmd


def source_state() -> str:
    """The commit the runs are made at, and whether the code differs from it."""
    commit = _git("rev-parse", "--short", "HEAD")
    dirty = " (with uncommitted changes)" if _git(
        "status", "--porcelain", "--", "swarm", "tools/compare_laws.py") else ""
    return f"`{commit}`{dirty}"


def section(cells: dict[tuple[str, str, str], Cell], experiments: Sequence[str],
            conditions: Sequence[tuple[str, str, tuple]], seeds: int, jobs: int,
            wall_s: float, state: str) -> list[str]:
    """The section's Markdown lines (between the markers); ``state``: the commit."""
    today = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d")
    runs = len(experiments) * len(conditions) * len(VARIANTS) * seeds
    lines = [
        BEGIN, "", "## The followers' laws compared", "",
        f"Generated by `{command(experiments, conditions, seeds, jobs)}` on "
        f"{today} at commit {state}: {runs} in-process runs "
        f"(`swarm.sweep`, {seeds} seed{'s' if seeds != 1 else ''} a cell), "
        f"{_duration(wall_s)} of wall time on 2 cores (shared).", "",
        "Every follower runs the law of its row (`swarm up CONFIG --law NAME`; docs/laws.md); "
        "*apf as printed* is `--law apf --preset paper`: Algorithm 1 and the leader's law "
        "exactly as printed, every refinement of ours off (the leader too, so it is the "
        "paper's method whole). The conditions act on every link and every controller: "
        "*latency 0.1 s ± 0.02 s* is `faults.latency_s = 0.1` with `faults.jitter_s = "
        "0.02` (uniform, in order); *dropout 0.2* is `faults.dropout = 0.2` (each message "
        "lost with probability 0.2); *pose noise 1 cm* is `noise.pose_sigma_m = 0.01` (the "
        "controllers see every position with Gaussian noise of σ = 1 cm; world and the "
        "metrics use the true poses).", "",
        "**What success means here.** Not the stop rule: it asks every robot to be within "
        "1 cm of its target at once, which no controller that sees its position with 1 cm "
        "of noise can be sure of, so every noisy run goes on to `sim.max_time_s` (600 s) "
        "whatever it does (docs/noise.md). A run *succeeds* when the formation **formed** "
        "(every robot, the leader included, inside the settling band of 5 cm and 0.05 rad, "
        "`[metrics]`, from some time on to the end of the run) with **no collision** and "
        "no robot parked. The long table gives the stop rule's count beside it.", "",
        "| law | condition | " + " | ".join(experiments) + " |",
        "|---|---|" + "---|" * len(experiments)]
    for label, _law, _preset in VARIANTS:
        for name, text, _v in conditions:
            lines.append(f"| {label} | {text} | " + " | ".join(
                overview_cell(cells[(e, label, name)]) for e in experiments) + " |")
    lines += ["", "Each cell: ✓ and the time to formation (the latest settling time, "
              "simulated s, the mean over the seeds), or **✗** and why: the first contact "
              "(of the first run that had one), or *not formed* (some robot outside the "
              "band at the end). With several seeds, k/N: the runs that succeeded.", ""]
    lines += long_table(cells, experiments, conditions)
    lines += ["", "![the laws compared](figures/laws.png)", "",
              "The figure: each panel one condition, the mean follower IAE (Σ |e_d| dt, "
              "m·s, the mean over the followers: how much distance error they carried on "
              "the way) per experiment and law; a red cross over a bar marks a cell that "
              "did not succeed. Under pose noise every run lasts the 600 s of "
              "`sim.max_time_s` (the stop rule is out of reach), so its IAE integrates the "
              "error of all of them, the noise floor included: compare it within the panel, "
              "not with the others.", ""]
    lines += findings(cells, experiments, conditions)
    full = tuple(experiments) == EXPERIMENTS and len(conditions) == len(CONDITIONS)
    if full and READING:
        lines += ["", *READING]
    return [*lines, "", END]


def long_table(cells: dict[tuple[str, str, str], Cell], experiments: Sequence[str],
               conditions: Sequence[tuple[str, str, tuple]]) -> list[str]:
    lines = ["<details><summary>Every cell: success, stop rule, time to formation, "
             "follower IAE, minimum separation, worst final error</summary>", "",
             "| exp | law | condition | success | stop rule | time to formation s "
             "| follower IAE m·s | min separation m | worst final error m |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|"]
    for e in experiments:
        for label, _law, _preset in VARIANTS:
            for name, text, _v in conditions:
                c = cells[(e, label, name)]
                lines.append(
                    f"| {e} | {label} | {text} | {c.ok}/{c.runs} | {c.stop_rule}/{c.runs} "
                    f"| {_num(c.time_to_formation_s, '.1f')} | {_num(c.follower_iae_m_s, '.1f')} "
                    f"| {_num(c.min_separation_m, '.2f')} | {_num(c.worst_error_m, '.3f')} |")
    return [*lines, "", "Time to formation: the mean over the runs that succeeded; IAE: the "
            "mean over the runs; minimum separation: the smallest centre-to-centre distance "
            "of two robots over the runs (contact below 0.30 m); worst final error: the "
            "largest final follower distance error |‖p_L − p_i‖ − d_i| over the runs.", "",
            "</details>"]


def findings(cells: dict[tuple[str, str, str], Cell], experiments: Sequence[str],
             conditions: Sequence[tuple[str, str, tuple]]) -> list[str]:
    """What the table shows, counted from it (the reading below is written from them)."""
    lines = ["**Counted from the table** (cells that did not succeed, of "
             f"{len(experiments)} experiments):", ""]
    for label, _law, _preset in VARIANTS:
        parts = []
        for name, text, _v in conditions:
            cs = {e: cells[(e, label, name)] for e in experiments}
            bad = [e for e, c in cs.items() if c.ok < c.runs]
            parts.append(f"{text}: " + (", ".join(bad) if bad else "none"))
        lines.append(f"- {label}: " + "; ".join(parts))
    return lines


def figure(cells: dict[tuple[str, str, str], Cell], experiments: Sequence[str],
           conditions: Sequence[tuple[str, str, tuple]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(conditions)
    cols = 2 if n > 1 else 1
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(7 * cols, 3.6 * rows + 0.6), squeeze=False,
                             sharey=True)
    width = 0.8 / len(VARIANTS)
    for ax, (name, text, _v) in zip(axes.flat, conditions, strict=False):
        for k, (label, _law, _preset) in enumerate(VARIANTS):
            xs = [i + (k - (len(VARIANTS) - 1) / 2) * width for i in range(len(experiments))]
            cs = [cells[(e, label, name)] for e in experiments]
            ys = [c.follower_iae_m_s for c in cs]
            ax.bar(xs, ys, width, label=label)
            bad = [(x, y) for x, y, c in zip(xs, ys, cs, strict=True)
                   if c.ok < c.runs and math.isfinite(y)]
            if bad:
                ax.plot([b[0] for b in bad], [b[1] for b in bad], "x", color="red", ms=9, mew=2)
        ax.set_title(text)
        ax.set_xticks(range(len(experiments)), experiments)
        ax.set_yscale("log")
        ax.set_ylabel("follower IAE (m·s)")
        ax.grid(alpha=0.3, axis="y")
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(VARIANTS), fontsize=9)
    fig.suptitle("The followers' laws on the paper's experiments (red ×: did not succeed)")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} min"


def _git(*args: str) -> str:
    done = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                          check=False)
    return done.stdout.strip() if done.returncode == 0 else "unknown"


def block_of(text: str) -> str | None:
    """The section between the markers of a page (with them), if it has one."""
    start, end = text.find(BEGIN), text.find(END)
    return text[start:end + len(END)] if start >= 0 and end > start else None


def splice(text: str, block: str) -> str:
    """The page with its section replaced by ``block`` (or ``block`` added at its end)."""
    old = block_of(text)
    if old is not None:
        return text.replace(old, block, 1)
    return text.rstrip("\n") + "\n\n" + block + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=1, help="seeds per cell (default 1)")
    ap.add_argument("--jobs", type=int, default=2, help="runs at a time (default 2)")
    ap.add_argument("--experiments", default=",".join(EXPERIMENTS),
                    help="comma-separated, default exp1..exp7")
    ap.add_argument("--conditions", default=",".join(c[0] for c in CONDITIONS),
                    help="comma-separated of " + ", ".join(c[0] for c in CONDITIONS))
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "results.md",
                    help="the page whose section is written (default docs/results.md)")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "figures" / "laws.png",
                    help="default docs/figures/laws.png")
    ap.add_argument("--runs", type=Path, metavar="CSV",
                    help="also write every run's row (sweep.csv's columns and the "
                         "experiment) to this file")
    args = ap.parse_args(argv)
    experiments = [e.strip() for e in args.experiments.split(",")]
    named = {c[0]: c for c in CONDITIONS}
    wrong = [c for c in args.conditions.split(",") if c.strip() not in named]
    if wrong or not set(experiments) <= set(EXPERIMENTS):
        ap.error(f"--conditions: one of {', '.join(named)}" if wrong
                 else f"--experiments: of {', '.join(EXPERIMENTS)}")
    conditions = [named[c.strip()] for c in args.conditions.split(",")]
    t0, state = time.perf_counter(), source_state()
    runs: list[dict[str, Any]] = []
    cells = measure(experiments, conditions, args.seeds, args.jobs, runs)
    if args.runs is not None:
        from swarm.runner.sweep.table import write_csv
        write_csv(args.runs, runs)
    wall_s = time.perf_counter() - t0
    figure(cells, experiments, conditions, args.figure)
    block = "\n".join(section(cells, experiments, conditions, args.seeds, args.jobs, wall_s,
                               state))
    doc = args.doc.read_text(encoding="utf-8") if args.doc.exists() else ""
    args.doc.write_text(splice(doc, block), encoding="utf-8")
    print(f"wrote {args.doc} and {args.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
