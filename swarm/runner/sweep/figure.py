"""``sweep.png``: one panel per outcome against one axis, a line per combination of the
others.

The panels: the worst final follower distance error (the paper's metric, over the
seeds), the mean completion time, the collisions (all seeds) and the success rate
(converged, no collision, none parked). The x axis is one axis of the sweep (the
first with more than one value, unless chosen); the names that move with it (a tuple
of axes) are not lines of their own. Names on the x axis (laws, presets) are placed
in the grid's order.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from swarm.config import ConfigError
from swarm.runner.sweep.axes import Axis, column_of

#: Lines beyond this many share one legend entry ("… and N more").
MAX_LEGEND = 12
#: The panels: (summary column, y label), the success rate computed.
PANELS = (("max_distance_error_m", "worst final follower distance error (m)"),
          ("mean_sim_time_s", "mean completion time (simulated s)"),
          ("collisions", "collisions (all seeds)"),
          ("success_rate", "success rate (converged, no collision)"))


def x_axis(axes: Sequence[Axis], chosen: str | None, flag: str = "--x") -> str | None:
    """The axis name the figure's x is: ``chosen`` (one of the sweep's), else the first
    with more than one value, else the first (None: the sweep has no axis)."""
    names = [n for a in axes for n in a.names]
    if chosen is not None:
        if chosen not in names:
            raise ConfigError(f"{flag}: {chosen!r} is no axis of this sweep (its axes: "
                              f"{', '.join(names) or 'none'})")
        return chosen
    varied = [a.names[0] for a in axes if len(a.values) > 1]
    first = varied or names
    return first[0] if first else None


def _lines(summary: Sequence[dict[str, Any]], axes: Sequence[Axis], x: str | None
           ) -> dict[tuple[tuple[str, Any], ...], list[dict[str, Any]]]:
    """The summary rows of each line: by the values of every varied axis not x's."""
    others = [column_of(n) for a in axes if len(a.values) > 1 and x not in a.names
              for n in a.names]
    lines: dict[tuple[tuple[str, Any], ...], list[dict[str, Any]]] = {}
    for s in summary:
        lines.setdefault(tuple((c, s[c]) for c in others), []).append(s)
    return lines


def plot_sweep(summary: Sequence[dict[str, Any]], axes: Sequence[Axis], x: str | None,
               path: Path, title: str) -> None:
    """Draw the summary into ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    x_col = column_of(x) if x is not None else None
    xs: list[Any] = list(dict.fromkeys(s[x_col] for s in summary)) if x_col else [None]
    numeric = all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in xs)
    place: dict[Any, float] = {v: (float(v) if numeric else float(i))
                               for i, v in enumerate(xs)}
    fig, panes = plt.subplots(2, 2, figsize=(13, 8.5))
    lines = _lines(summary, axes, x)
    for n, (key, rows) in enumerate(lines.items()):
        at_of: dict[int, float] = {id(s): place[s[x_col]] if x_col else 0.0 for s in rows}
        pts = sorted(rows, key=lambda s: at_of[id(s)])
        at = [at_of[id(s)] for s in pts]
        label = ", ".join(f"{c} {_text(v)}" for c, v in key) or "all runs"
        if n >= MAX_LEGEND:
            label = f"… and {len(lines) - MAX_LEGEND} more" if n == MAX_LEGEND else "_"
        for ax, (col, _ylabel) in zip(panes.flat, PANELS, strict=True):
            ax.plot(at, [_y(s, col) for s in pts], "o-", label=label)
    err = panes.flat[0]
    err.axhline(0.1, color="grey", ls="--", lw=1, label="paper's 0.1 m")
    err.set_yscale("symlog", linthresh=0.01)
    err.set_ylim(bottom=0)
    panes.flat[2].set_ylim(bottom=0, top=1.1 * max([1.0, *(s["collisions"] for s in summary)]))
    panes.flat[2].yaxis.set_major_locator(MaxNLocator(integer=True))
    panes.flat[3].set_ylim(-0.05, 1.05)
    for ax, (_col, ylabel) in zip(panes.flat, PANELS, strict=True):
        ax.set_ylabel(ylabel)
        ax.set_xlabel(x_col or "")
        ax.grid(alpha=0.3)
        if not numeric:
            ax.set_xticks(range(len(xs)), [_text(v) for v in xs])
    err.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _y(s: dict[str, Any], col: str) -> float:
    return s["succeeded"] / s["runs"] if col == "success_rate" else float(s[col])


def _text(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)
