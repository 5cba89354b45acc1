"""What ``swarm replay`` shows of a replay: a summary (rich) and a figure (matplotlib).

The summary says what was replayed (robot, law, seed, ticks), then "identical" or
the first tick whose command differs, both commands field by field and their
difference, and over the whole replay the largest |Δv| and |Δω|. The figure draws
v and ω against time, logged (solid) and replayed (dashed), the first difference
marked.
"""

from __future__ import annotations

from pathlib import Path

from rich.console import Group, RenderableType
from rich.table import Table
from rich.text import Text

from swarm.logs.figure import save_figure
from swarm.logs.replay import Replayed
from swarm.model.replay import FIELDS, Mismatch, Sent

_LABELS = {"v": "v (m/s)", "omega": "ω (rad/s)", "obs_tick": "obs_tick", "rx": "rx",
           "law_fault": "law_fault"}


def _shown(sent: Sent, name: str) -> str:
    value = getattr(sent, name)
    if value is None:
        return "—"
    if name == "rx":
        return "dropped" if value[0] else f"delayed {value[1]!r} s"
    if name == "law_fault":
        return f"{value[0]}: {value[1]}"
    return repr(value)  # every digit: a difference in the last bit shows


def _mismatch_table(m: Mismatch) -> Table:
    when = f"tick {m.logged.tick} (t = {m.logged.t:.2f} s)"
    table = Table(title=f"first difference: {when}", title_justify="left")
    for column in ("", "logged", "replayed", "replayed − logged"):
        table.add_column(column, no_wrap=True)
    for name in FIELDS:
        delta = {"v": f"{m.dv:+.3g}", "omega": f"{m.domega:+.3g}"}.get(name, "")
        style = "bold red" if name in m.fields else None
        table.add_row(_LABELS[name], _shown(m.logged, name), _shown(m.replayed, name),
                      delta, style=style)
    return table


def render_replay(r: Replayed) -> RenderableType:
    """The summary of a replay (see the module docstring)."""
    c = r.comparison
    head = Table.grid(padding=(0, 2))
    head.add_column(style="bold")
    head.add_column()
    head.add_row("replay", f"{r.robot} of {r.path}")
    law = f"{r.law} (instead of the run's)" if r.what_if else f"{r.law} (the run's)"
    head.add_row("law", f"{law} · seed {r.seed} · {r.robot} from the {r.joined}")
    if c.pairs:
        t0, t1 = c.pairs[0][0].t, c.pairs[-1][0].t
        head.add_row("ticks", f"{r.first_tick} … {r.last_tick} (t = {t0:.2f} … {t1:.2f} s): "
                              f"{c.compared:,} logged commands compared")
    if c.identical:
        head.add_row("result", Text(f"identical: all {c.compared:,} commands as logged, "
                                    "to the bit", style="bold green"))
    elif c.compared == 0:
        head.add_row("result", Text(f"nothing to compare: the log holds no command of "
                                    f"{r.robot} on a tick it was in", style="bold red"))
    elif c.first is not None:
        head.add_row("result", Text(
            f"differs from tick {c.first.logged.tick} (t = {c.first.logged.t:.2f} s): "
            f"{c.differing:,} of {c.compared:,} commands differ", style="bold red"))
        head.add_row("largest", f"|Δv| = {c.max_dv[0]:.3g} m/s (tick {c.max_dv[1]}), "
                                f"|Δω| = {c.max_domega[0]:.3g} rad/s (tick {c.max_domega[1]})")
    if c.unreplayed:
        head.add_row("not replayed", Text(f"{c.unreplayed:,} logged commands of ticks no "
                                          "clock of the log gave it", style="red"))
    if c.unlogged:
        head.add_row("not logged", f"{c.unlogged:,} ticks replayed with no command logged "
                                   "(its controller was gone, or the log ends mid-tick)")
    parts: list[RenderableType] = [head]
    if c.first is not None:
        parts += [Text(""), _mismatch_table(c.first)]
    return Group(*parts)


def plot_replay(r: Replayed, out: Path) -> Path:
    """v and ω against time, logged and replayed, into the figure ``out`` (a path from
    :func:`~swarm.logs.figure.figure_path`); returns it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pairs = r.comparison.pairs
    t = [a.t for a, _ in pairs]
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    first = r.comparison.first
    for ax, name in zip(axes, ("v", "omega"), strict=True):
        ax.plot(t, [getattr(a, name) for a, _ in pairs], color="0.2", lw=1.6, label="logged")
        ax.plot(t, [getattr(b, name) for _, b in pairs], color="tab:orange", lw=1.2, ls="--",
                label=f"replayed ({r.law})")
        if first is not None:
            ax.axvline(first.logged.t, color="tab:red", ls=":", lw=1,
                       label=f"first difference (tick {first.logged.tick})")
        ax.set_ylabel(_LABELS[name])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    axes[-1].set_xlabel("simulated time (s)")
    verdict = "identical" if r.comparison.identical else "differs"
    axes[0].set_title(f"{r.robot}: logged and replayed commands ({verdict})")
    fig.tight_layout()
    return save_figure(fig, out)
