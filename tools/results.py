"""Regenerate docs/results.md: the paper's seven experiments, paper vs swarm.

    python tools/results.py            # in-process runs (the reference)
"""

from __future__ import annotations

import sys
from pathlib import Path

from rich.console import Console
from rich.progress import track

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from swarm.config import load_config, to_scenario  # noqa: E402
from swarm.run.inprocess import run_in_process  # noqa: E402
from swarm.run.outputs import ACCURACY_M, ACCURACY_RAD, errors_of  # noqa: E402
from swarm.run.report import paper_errors  # noqa: E402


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
    lines += figures()
    (ROOT / "docs" / "results.md").write_text("\n".join(lines))
    Console().print(f"wrote {ROOT / 'docs' / 'results.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
