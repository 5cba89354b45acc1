"""Regenerate docs/results.md: the paper's seven experiments, paper vs swarm.

    python tools/results.py            # in-process runs (the reference)

Three tables: ours against the paper's reported final poses; the method as the
paper prints it (``preset = "paper"``) beside ours, with what goes wrong where;
and an ablation, each refinement of ours alone on top of the printed followers.
The section between ``tools/compare_laws.py``'s markers (the laws compared) is
that script's: it is kept as it is, at the end of the page.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rich.console import Console
from rich.progress import track

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from swarm.config import load_config, to_scenario  # noqa: E402
from swarm.runner.inprocess import run_in_process  # noqa: E402
from swarm.runner.outputs import ACCURACY_M, ACCURACY_RAD, errors_of  # noqa: E402
from swarm.runner.report import paper_errors  # noqa: E402

sys.path.insert(0, str(ROOT / "tools"))
from compare_laws import block_of, splice  # noqa: E402  (the laws' section, kept)


def figures() -> list[str]:
    """Run exp7 once more with its log and draw the paper's figures for it."""
    import tempfile

    from swarm.cli import main as swarm_main
    from swarm.logs.plot import plot_run

    out_png = ROOT / "docs" / "figures" / "exp7.png"
    out_png.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        swarm_main(["up", str(ROOT / "configs" / "exp7.toml"), "--in-process", "--out", tmp])
        plot_run(Path(tmp) / "run.mcap", out_png)
    return ["## exp7, as the paper draws it", "",
            "Trajectories (left, like the paper's Fig. 11: obstacles grey, A* path dashed, "
            "leader red, followers in yellows, start arrows, goal star) and each robot's "
            "distance and angle error against time (like Fig. 18). Made with "
            "`swarm log plot run.mcap`.", "", "![exp7](figures/exp7.png)", ""]


#: The ablation: (label, leader as printed?, APF switches set on top of Algorithm 1).
ABLATION = [
    ("as printed (preset paper)", True, {}),
    ("printed followers, our leader", False, {}),
    ("+ line-of-sight guidance", False, {"guidance": "line_of_sight"}),
    ("+ swirl", False, {"swirl": 1.0}),
    ("+ cosine speed alignment", False, {"speed_alignment": "cosine"}),
    ("+ heading gain 2", False, {"heading_gain": 2.0}),
    ("+ align heading in the slot", False, {"align_heading": True}),
    ("ours (preset swarm)", False, None),
]


def run_variant(cfg, printed_leader: bool, apf: dict | None):
    """One in-process run of ``cfg`` with the paper's switches, then ``apf`` on top
    (None: our defaults, untouched)."""
    import dataclasses

    from swarm.config import PAPER_APF, PAPER_LEADER

    sc = to_scenario(cfg)
    if apf is not None:
        sc = dataclasses.replace(sc, apf=dataclasses.replace(sc.apf, **{**PAPER_APF, **apf}))
        if printed_leader:
            sc = dataclasses.replace(sc, gains=dataclasses.replace(sc.gains, **PAPER_LEADER))
    return run_in_process(sc, cfg.sim.seed, keep_trajectory=False)


def outcome_cell(out) -> str:
    """What a run did, in a few words: the first collision, or the time to formation."""
    if out.world.collisions:
        c = out.world.collisions[0]
        return f"collision {c['a']}–{c['b']} at {c['time_s']:.1f} s"
    if not out.completed:
        return f"not converged ({out.reason})"
    formation = out.done["metrics"]["time_to_formation_s"]
    return f"ok, formation at {formation:.1f} s" if formation is not None else "ok"


def method_tables() -> list[str]:
    """The printed method beside ours, and the ablation, on all seven experiments."""
    cfgs = [load_config(ROOT / "configs" / f"exp{i}.toml") for i in range(1, 8)]
    cells = {label: [outcome_cell(run_variant(c, printed, apf)) for c in cfgs]
             for label, printed, apf in track(ABLATION, description="ablation")}
    head = "| | " + " | ".join(c.name for c in cfgs) + " |"
    rule = "|---" * (len(cfgs) + 1) + "|"
    lines = ["## The method as printed, and what each of our refinements does", "",
             "`swarm up CONFIG --preset paper` runs Algorithm 1 and the leader's law "
             "(eq. 12) exactly as printed: no line-of-sight guidance, no swirl, no speed "
             "alignment, heading gain 1, no turn onto the leader's heading in the slot, and "
             "a leader that applies v = k_ρ ρ, ω = k_α α + k_β β towards every waypoint, "
             "forwards only. Each cell: the first collision (who with what, when), or the "
             "time to formation (every robot's error within 5 cm and 0.05 rad from then on). "
             "The rows below the first add one refinement of ours at a time to the printed "
             "followers (with our leader); the last row is our default.", "", head, rule]
    for label, _p, _a in ABLATION:
        lines.append(f"| {label} | " + " | ".join(cells[label]) + " |")
    lines += ["", "Read from the table (this run; each cell is a deterministic run): a row "
              "with a collision is a method that fails that experiment. The printed followers "
              "fail exp5 and exp7 behind our leader but not behind the printed one, whose "
              "forwards-only full law takes another path to the goal; of our four follower "
              "changes, cosine speed alignment alone and heading gain 2 alone each remove "
              "every collision, while line-of-sight guidance alone or swirl alone add "
              "collisions with obstacle cells (a follower sent round or along a wall at "
              "Algorithm 1's full speed while it still turns); only the combination of all of "
              "them is what our default runs.", ""]
    return lines


def main() -> int:
    rows = []
    for i in track(range(1, 8), description="running exp1..exp7"):
        path = ROOT / "configs" / f"exp{i}.toml"
        cfg = load_config(path)
        out = run_in_process(to_scenario(cfg), cfg.sim.seed, keep_trajectory=False)
        ours = errors_of(to_scenario(cfg), out.world.poses)
        paper = paper_errors(cfg, to_scenario(cfg)) or {}
        for rid, (d, a) in ours.items():
            pd, pa = paper.get(rid, (float("nan"), float("nan")))
            rows.append((cfg.name, rid, out.sim_time_s, cfg.paper.duration_s, d, a, pd, pa,
                         out.completed and not out.world.collisions,
                         out.world.min_separation, out.world.min_clearance))
    lines = [
        "# Results: the paper's seven experiments",
        "",
        "Regenerate with `python tools/results.py` (in-process reference runs; the",
        "distributed runs produce the same poses bit for bit, see docs/architecture.md).",
        "Errors use the paper's metrics: the leader's distance and wrapped heading error",
        "to the goal pose; a follower's |‖p_L − p_i‖ − d_i| and wrapped φ error. The",
        "paper's columns apply the same metrics to the final poses it reports.",
        f"Our bar: ≤ {ACCURACY_M} m and ≤ {ACCURACY_RAD} rad for every robot; the paper claims",
        "< 0.1 m and < 0.1 rad (and misses it in exp6: 0.30 rad).",
        "",
        "| exp | robot | swarm time s | paper time s | swarm dist m | swarm angle rad "
        "| paper dist m | paper angle rad | ok | min sep m | min clearance m |",
        "|---|---|---:|---:|---:|---:|---:|---:|---|---:|---:|",
    ]
    for name, rid, t, pt, d, a, pd, pa, ok, sep, clr in rows:
        lines.append(f"| {name} | {rid} | {t:.1f} | {pt:.1f} | {d:.4f} | {a:.4f} | {pd:.3f} | "
                     f"{pa:.3f} | {'yes' if ok else 'NO'} | {sep:.2f} | {clr:.2f} |")
    lines += ["", "`min sep`: smallest centre-to-centre distance between any two robots "
              "(contact below 0.30 m); `min clearance`: smallest gap between a robot's "
              "edge and an obstacle cell.", ""]
    lines += method_tables()
    lines += figures()
    page = ROOT / "docs" / "results.md"
    kept = block_of(page.read_text(encoding="utf-8")) if page.exists() else None
    text = "\n".join(lines)
    page.write_text(text if kept is None else splice(text, kept))
    Console().print(f"wrote {ROOT / 'docs' / 'results.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
