"""``swarm log plot FILE [-o PNG]``: the paper's figures for one run.

Left, like the paper's Figs. 5–11: obstacles, the A* path, every robot's
trajectory (leader red, followers in yellows, as in the paper), start poses
and the goal pose. Middle and right, like Figs. 12–18: each robot's distance
and angle error against time, with the paper's metrics (leader: to the goal
pose; follower: |‖p_L − p_i‖ − d_i| and the wrapped φ error).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from swarm.config import Config
from swarm.logs.reader import RunLog, leader_goal
from swarm.model.formation import robot_errors


@dataclass
class RunSeries:
    name: str
    poses: dict[str, list[tuple[float, float, float, float]]] = field(default_factory=dict)
    errors: dict[str, list[tuple[float, float, float]]] = field(default_factory=dict)
    path: list[list[float]] = field(default_factory=list)
    settling_s: dict[str, float | None] = field(default_factory=dict)  # from world's metrics


def load_series(log: RunLog) -> tuple[Config, RunSeries]:
    """Every robot's (t, x, y, θ) and (t, distance error, angle error) from the clock."""
    cfg = log.config()
    if cfg is None:
        raise ValueError(f"{log.path}: no config in the log's metadata")
    series = RunSeries(cfg.name)
    slots, goal = log.slots(cfg), leader_goal(cfg)
    refs = log.references(cfg)
    clock = log.topic("clock")
    for m in log.messages([clock] if clock else []):
        t = float(m.msg["t"])
        poses = {r: (p[0], p[1], p[2]) for r, p in m.msg["poses"].items()}
        for r, p in poses.items():
            series.poses.setdefault(r, []).append((t, *p))
        for r, (d, a) in robot_errors(goal, poses, slots, refs).items():
            series.errors.setdefault(r, []).append((t, d, a))
    path = log.last("path/leader")
    if path is not None:
        series.path = path.msg["points"]
    done = log.last("event/done")
    metrics = (done.msg.get("metrics") or {}) if done is not None else {}
    series.settling_s = {r: m.get("settling_time_s")
                         for r, m in (metrics.get("robots") or {}).items()}
    return cfg, series


def _colour(robot: str, index: int, n: int) -> tuple[float, float, float]:
    if robot == "leader":
        return (0.85, 0.1, 0.1)
    shade = index / max(n - 1, 1)
    return (0.95, 0.55 + 0.35 * (1 - shade), 0.05 + 0.3 * shade)


def plot_run(path: str | Path, out: str | Path | None = None) -> tuple[Path, list[str]]:
    """Write the figure; returns its path and the robots drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    path = Path(path)
    out = Path(out) if out else path.with_suffix(".png")
    if out.is_dir():
        raise ValueError(f"-o: {out} is a folder; give a file name")
    if not out.suffix:
        out = out.with_suffix(".png")  # what matplotlib would write (and we report)
    with RunLog(path) as log:
        cfg, series = load_series(log)
    robots = sorted(series.poses, key=lambda r: (r != "leader", r))
    fig, (ax_map, ax_d, ax_a) = plt.subplots(1, 3, figsize=(17, 5.2),
                                             gridspec_kw={"width_ratios": [1.25, 1, 1]})
    for ox, oy in cfg.world.obstacles:
        ax_map.add_patch(Rectangle((ox - 0.5, oy - 0.5), 1, 1, color="0.35", zorder=1))
    if series.path:
        pts = np.array(series.path)
        ax_map.plot(pts[:, 0], pts[:, 1], "k--", lw=1, label="A* path", zorder=2)
    drawn = []
    followers = [r for r in robots if r != "leader"]
    for robot in robots:
        track = np.array(series.poses[robot])
        colour = _colour(robot, followers.index(robot) if robot != "leader" else 0,
                         len(followers))
        ax_map.plot(track[:, 1], track[:, 2], color=colour, lw=1.6, label=robot, zorder=3)
        x0, y0, th0 = track[0, 1:]
        ax_map.annotate("", xy=(x0 + 0.5 * math.cos(th0), y0 + 0.5 * math.sin(th0)),
                        xytext=(x0, y0), arrowprops={"arrowstyle": "->", "color": colour})
        ax_map.plot([track[-1, 1]], [track[-1, 2]], "o", color=colour, ms=5, zorder=4)
        t, d, a = (np.array(series.errors[robot]).T if series.errors.get(robot)
                   else ([], [], []))
        ax_d.plot(t, d, color=colour, lw=1.3, label=robot)
        ax_a.plot(t, a, color=colour, lw=1.3, label=robot)
        settled = series.settling_s.get(robot)
        if settled is not None:  # from here on within the band: dashed, its colour
            for ax in (ax_d, ax_a):
                ax.axvline(settled, color=colour, ls="--", lw=0.9)
        drawn.append(robot)
    gx, gy, gth = cfg.leader.goal
    ax_map.annotate("", xy=(gx + 0.7 * math.cos(gth), gy + 0.7 * math.sin(gth)),
                    xytext=(gx, gy), arrowprops={"arrowstyle": "-|>", "color": "green",
                                                 "lw": 2})
    ax_map.plot([gx], [gy], "*", color="green", ms=12, label="goal", zorder=5)
    ax_map.set_aspect("equal")
    ax_map.grid(alpha=0.3)
    ax_map.set_xlabel("x (m)")
    ax_map.set_ylabel("y (m)")
    ax_map.set_title(f"{series.name}: trajectories")
    ax_map.legend(fontsize=7, loc="best")
    for ax, what in ((ax_d, "distance error (m)"), (ax_a, "angle error (rad)")):
        ax.axhline(0.1, color="grey", ls=":", lw=1)
        ax.set_yscale("symlog", linthresh=0.01)
        ax.set_ylim(bottom=0)
        ax.set_xlabel("simulated time (s)")
        ax.set_ylabel(what)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    ax_d.set_title("distance errors (dotted: the paper's 0.1; dashed: settled)")
    ax_a.set_title("angle errors")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out, drawn

