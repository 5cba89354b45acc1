"""``swarm log export FILE --format csv|parquet|ros2``: a run log in other tools' formats.

One module per format (:mod:`.csv`, :mod:`.parquet`, :mod:`.ros2`), all built on
one table (:mod:`.table`: a row per robot per tick). A format that needs an
optional extra (Parquet: pyarrow; ROS 2: rosbags) imports it only when asked
for, and its absence is one line naming the extra to install. Every output is
written to a temporary sibling and renamed when complete.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

from swarm.logs.export.csv import export_csv


@dataclass(frozen=True)
class Format:
    """An export format: what it needs, where it writes by default, what it counts."""

    name: str
    needs: tuple[str, ...]  # modules of the extra (none: the core install has them)
    extra: str
    suffix: str  # of the default output, beside the log ("_ros2": a folder)
    counts: str  # what the count an export returns counts


FORMATS = {f.name: f for f in (
    Format("csv", (), "", ".csv", "rows"),
    Format("parquet", ("pyarrow", "pyarrow.parquet"), "parquet", ".parquet", "rows"),
    Format("ros2", ("rosbags",), "ros2", "_ros2", "messages"),
)}


def format_of(name: str) -> Format:
    """The format called ``name``, its extra there; ValueError (one line) if not."""
    fmt = FORMATS.get(name)
    if fmt is None:
        raise ValueError(f"--format: {name!r} is no format ({', '.join(FORMATS)})")
    for module in fmt.needs:
        try:
            importlib.import_module(module)
        except ImportError:
            raise ValueError(f"--format: {name} needs {module.split('.')[0]}: "
                             f"pip install 'swarm[{fmt.extra}]'") from None
    return fmt


def default_out(path: Path, fmt: Format) -> Path:
    """Where an export goes without ``-o``: beside the log, named after it."""
    if fmt.suffix.startswith("."):
        return path.with_suffix(fmt.suffix)
    return path.with_name(path.stem + fmt.suffix)


def export(path: Path, name: str, out: Path | None = None, force: bool = False
           ) -> tuple[Path, int, str]:
    """Export the log at ``path`` as format ``name``: (the output, its count, what it
    counts). ValueError (one line) for bad input, before anything is written."""
    fmt = format_of(name)
    out = out or default_out(path, fmt)
    if name == "csv":
        written, count = export_csv(path, out)
    elif name == "parquet":
        from swarm.logs.export.parquet import export_parquet
        if out.resolve() == path.resolve():
            raise ValueError(f"-o: {out} is the log itself; give another file")
        written, count = export_parquet(path, out)
    else:
        from swarm.logs.export.ros2 import export_ros2
        written, count = export_ros2(path, out, force)
    return written, count, fmt.counts


__all__ = ["FORMATS", "Format", "default_out", "export", "export_csv", "format_of"]
