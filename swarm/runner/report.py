"""Rich tables of a run's result beside the paper's numbers."""

from __future__ import annotations

from collections.abc import Sequence

from rich import box
from rich.console import Console
from rich.table import Table

from swarm.config import Config
from swarm.model.kinematics import Pose
from swarm.model.scenario import Scenario
from swarm.runner.outputs import ACCURACY_M, ACCURACY_RAD, errors_of
from swarm.runner.result import Result


def paper_errors(cfg: Config, sc: Scenario) -> dict[str, tuple[float, float]] | None:
    """The paper's metrics applied to the final poses the paper reports."""
    p = cfg.paper
    if p is None or p.final_leader is None:
        return None
    poses: dict[str, Pose] = {"leader": (p.final_leader[0], p.final_leader[1],
                                         p.final_leader[2])}
    for rid, pose in zip(sc.follower_ids, p.final_followers, strict=False):
        poses[rid] = (pose[0], pose[1], pose[2])
    return errors_of(sc, poses)


def _fmt(x: float | None, digits: int = 3) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def _pose(p: Sequence[float] | None) -> str:
    return "—" if p is None else f"{p[0]:.2f} {p[1]:.2f} {p[2]:.2f}"


def result_table(cfg: Config, sc: Scenario, result: Result) -> Table:
    """The run's final poses and errors beside the paper's (a rich table)."""
    paper = paper_errors(cfg, sc) or {}
    paper_poses: dict[str, Sequence[float]] = {}
    if cfg.paper is not None and cfg.paper.final_leader is not None:
        paper_poses["leader"] = list(cfg.paper.final_leader)
        paper_poses.update(zip(cfg.follower_ids, cfg.paper.final_followers, strict=False))
    title = f"{cfg.name}: sim {result.sim_time_s:.1f} s"
    if cfg.paper is not None and cfg.paper.duration_s:
        title += f" (paper {cfg.paper.duration_s:.1f} s)"
    table = Table(title=title, box=box.SIMPLE_HEAD, padding=(0, 1), caption=(
        f"errors, the paper's metrics: leader to its goal pose; followers "
        f"|‖p_L−p_i‖−d| and φ error (L: its reference, f1 for f2→f1). "
        f"Bar ≤ {ACCURACY_M} m, ≤ {ACCURACY_RAD} rad."))
    for col, width in (("robot", 6), ("final x y θ", 15), ("err m", 6), ("rad", 6),
                       ("paper x y θ", 15), ("err m", 5), ("rad", 5)):
        table.add_column(col, justify="left" if col == "robot" else "right",
                         min_width=width, no_wrap=True)
    for r in result.robots:
        pd, pa = paper.get(r.id, (None, None))
        ok = (r.distance_error_m is not None and r.distance_error_m <= ACCURACY_M
              and r.angle_error_rad is not None and r.angle_error_rad <= ACCURACY_RAD)
        style = "green" if ok else "red"
        ref = r.reference or "leader"  # a chain's follower: errors against its reference
        table.add_row(r.id if ref == "leader" else f"{r.id}→{ref}", _pose(r.final_pose),
                      f"[{style}]{_fmt(r.distance_error_m, 4)}[/]",
                      f"[{style}]{_fmt(r.angle_error_rad, 4)}[/]",
                      _pose(paper_poses.get(r.id)), _fmt(pd), _fmt(pa))
    return table


def transient_table(result: Result) -> Table:
    """How each robot got there: settling time, IAE, path length, control effort."""
    band = result.settling_band
    table = Table(title=f"transient: time to formation {_fmt(result.time_to_formation_s, 1)} s",
                  box=box.SIMPLE_HEAD, padding=(0, 1), caption=(
                      f"settled: error within {band.m} m and {band.rad} rad "
                      "from then on; IAE ∫|e| dt; effort ∫ v² + ω² dt"))
    for col in ("robot", "settled s", "IAE m·s", "IAE rad·s", "peak after m", "path m",
                "effort"):
        table.add_column(col, justify="left" if col == "robot" else "right", no_wrap=True)
    for r in result.robots:
        table.add_row(r.id, _fmt(r.settling_time_s, 1),
                      _fmt(r.iae_distance_m_s, 2), _fmt(r.iae_angle_rad_s, 2),
                      _fmt(r.peak_error_after_settling_m, 3),
                      _fmt(r.path_length_m, 1), _fmt(r.control_effort, 2))
    return table


def own_metrics_table(result: Result) -> Table:
    """The config's own metrics ([metrics] plugins), and the plug-ins that failed."""
    table = Table(title="metrics of the config ([metrics] plugins)", box=box.SIMPLE_HEAD,
                  padding=(0, 1))
    table.add_column("metric", no_wrap=True)
    table.add_column("value", justify="right")
    for name, value in (result.metrics or {}).items():
        table.add_row(name, "—" if value is None else f"{value:.6g}")
    for plugin, error in (result.metric_errors or {}).items():
        table.add_row(f"[red]{plugin}[/]", f"[red]{error}[/]")
    return table


def print_summary(console: Console, cfg: Config, sc: Scenario, result: Result) -> None:
    """The result tables, then one line of outcome, and every collision."""
    console.print(result_table(cfg, sc, result))
    if any(r.has_transient for r in result.robots):
        console.print(transient_table(result))
    if result.metrics is not None:
        console.print(own_metrics_table(result))
    if result.succeeded:
        status = "[green]converged, no collision[/]"
    elif result.collisions:
        status = "[red]collision[/]"
    else:
        status = f"[red]{result.reason or 'did not converge'}[/]"
    console.print(
        f"{status} · ticks {result.ticks} · wall {result.wall_time_s:.2f} s · "
        f"min separation {_fmt(result.min_separation_m, 2)} m · "
        f"min obstacle clearance {_fmt(result.min_obstacle_clearance_m, 2)} m")
    for c in result.collisions:
        console.print(f"[red]collision[/] {c.a} – {c.b} at t = {c.time_s:.2f} s")
