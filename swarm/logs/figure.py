"""A figure file of a log tool: its name checked before any work, written whole or not
at all (``swarm replay --plot``, ``swarm log diff -o``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from swarm.files import write_file_atomic


def figure_path(out: str | Path, flag: str) -> Path:
    """The file a figure goes to: ``out``, ``.png`` added if it has no suffix; ValueError
    (``flag: reason``) for a folder or a format matplotlib does not write."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    path = Path(out)
    if path.is_dir():
        raise ValueError(f"{flag}: {path} is a folder; give a file name")
    if not path.suffix:
        path = path.with_suffix(".png")
    formats = Figure().canvas.get_supported_filetypes()
    if path.suffix[1:].lower() not in formats:
        raise ValueError(f"{flag}: {path}: matplotlib writes no {path.suffix} (it writes "
                         f"{', '.join(sorted(formats))})")
    return path


def save_figure(fig: Any, path: Path, dpi: int = 110) -> Path:
    """Write the matplotlib figure ``fig`` to ``path`` (from :func:`figure_path`) via a
    temporary file, and close it."""
    import matplotlib.pyplot as plt

    try:
        write_file_atomic(path, lambda tmp: fig.savefig(tmp, dpi=dpi,
                                                        format=path.suffix[1:].lower()))
    finally:
        plt.close(fig)
    return path
