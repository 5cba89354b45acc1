"""``swarm log info|cat|plot|view|export|serve|recover|verify``."""

from __future__ import annotations

import argparse
import errno
import math
import struct
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

from rich.console import Console

from swarm.config import ConfigError

T = TypeVar("T")


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("log", help="inspect a run log (MCAP)")
    logs = p.add_subparsers(dest="log_command", required=True)
    i = logs.add_parser("info", help="duration, counts and rates per channel, metadata, outcome")
    i.add_argument("file")
    c = logs.add_parser("cat", help="print messages")
    c.add_argument("file")
    c.add_argument("--topic", metavar="GLOB", help="e.g. '*/pose/f1' or '/foxglove/*'")
    c.add_argument("--start", type=float, metavar="S", help="from this simulated time")
    c.add_argument("--end", type=float, metavar="S", help="to this simulated time")
    c.add_argument("--format", choices=("text", "ndjson"), default="text")
    pl = logs.add_parser("plot", help="the paper's figures for this run (PNG)")
    pl.add_argument("file")
    pl.add_argument("-o", "--out", metavar="PNG", help="default: FILE with .png")
    v = logs.add_parser("view", help="terminal UI: channels, time cursor, map, errors")
    v.add_argument("file")
    e = logs.add_parser("export", help="one row per robot per tick (CSV, Parquet): poses, "
                                       "commands, errors; or a ROS 2 bag")
    e.add_argument("file")
    # not choices=: an unknown format is then one line, as every other bad input
    e.add_argument("--format", default="csv", metavar="FORMAT",
                   help="csv (default), parquet (pip install 'swarm[parquet]'), ros2 "
                        "(a rosbag2 folder, MCAP storage; pip install 'swarm[ros2]')")
    e.add_argument("-o", "--out", metavar="OUT",
                   help="default: FILE with .csv or .parquet; for ros2 the folder "
                        "FILE's name + _ros2")
    e.add_argument("--force", action="store_true",
                   help="replace an existing ros2 bag folder (a file is replaced anyway)")
    s = logs.add_parser("serve", help="play the log's Foxglove channels to Foxglove "
                                      "(WebSocket), with seek")
    s.add_argument("file")
    s.add_argument("--rate", type=float, default=1.0, metavar="R",
                   help="R x real time (default 1; Foxglove's speed control changes it)")
    s.add_argument("--host", default="127.0.0.1", help="address to listen on (127.0.0.1)")
    s.add_argument("--port", type=int, default=8765,
                   help="port to listen on (8765); open ws://HOST:PORT in Foxglove")
    s.add_argument("--loop", action="store_true", help="start over at the end")
    s.add_argument("--insecure", action="store_true",
                   help="allow a --host other hosts can reach (the server has no "
                        "authentication: anyone there sees every pose of the log)")
    r = logs.add_parser("recover", help="rewrite a truncated log into a valid one")
    r.add_argument("file")
    r.add_argument("-o", "--out", metavar="OUT", help="default: FILE, .mcap -> .recovered.mcap")
    vf = logs.add_parser("verify", help="check the log holds every message world put "
                                        "(done's counts): exit 0, or 1 naming the first missing")
    vf.add_argument("file")
    d = logs.add_parser("diff", help="where two runs part (the first differing message) "
                                     "and each robot's distance between them over time")
    d.add_argument("file", metavar="A", help="a run's log")
    d.add_argument("other", metavar="B", help="another run's log")
    d.add_argument("-o", "--out", metavar="FIGURE",
                   help="also draw the distances against time (PNG unless FIGURE says)")


def _damage() -> tuple[type[BaseException], ...]:
    """What reading a damaged MCAP file raises: the mcap library's errors (a chunk's CRC
    too: the reader checks them, swarm.logs.reader), and what a torn or garbled record
    makes of a seek, a length or a decompression (zstd's own error for a garbled
    chunk)."""
    from mcap.exceptions import McapError
    from zstandard import ZstdError
    return (McapError, ZstdError, OSError, OverflowError, EOFError, struct.error,
            MemoryError, *_garbled())


def _garbled() -> tuple[type[ValueError], ...]:
    """The ValueErrors of :func:`_damage`: a garbled record, not a bad argument."""
    from mcap.stream_reader import CRCValidationError
    return (UnicodeDecodeError, CRCValidationError)


@contextmanager
def _value_errors_are_arguments() -> Iterator[None]:
    """A ValueError of a command's own work is one line (a ConfigError: a bad
    argument); a garbled record's, a ValueError too, goes on to :func:`reading`,
    which names the file."""
    try:
        yield
    except _garbled():
        raise
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def run(args: argparse.Namespace, console: Console) -> int:
    from swarm.logs.reader import check_log_file  # (not at the parser's import)

    path = check_log_file(args.file)
    if args.log_command == "verify":
        return reading(path, lambda: _verify(path, console))
    return reading(path, lambda: _run(path, args, console))


def reading(path: Path, read: Callable[[], T]) -> T:
    """``read()`` of the log at ``path``; what a damaged file makes it raise becomes one
    line naming ``path`` (a ConfigError)."""
    try:
        return read()
    except _damage() as exc:
        if isinstance(exc, OSError) and (exc.filename not in (None, str(path), path)
                                         or exc.errno not in (None, errno.EINVAL)):
            raise  # another file (an output), or no sign of damage: reported as such
        reason = (exc.strerror if isinstance(exc, OSError) and exc.strerror else
                  str(exc) or type(exc).__name__)
        raise ConfigError(f"{path}: cannot be read as an MCAP log ({reason}); "
                          "if its writer was killed, swarm log recover rewrites it") from None


def _run(path: Path, args: argparse.Namespace, console: Console) -> int:
    if args.log_command == "info":
        from swarm.logs.info import print_info
        return print_info(path, console)
    if args.log_command == "cat":
        return _cat(path, args)
    if args.log_command == "plot":
        from swarm.logs.plot import plot_run
        with _value_errors_are_arguments():
            out, robots = plot_run(path, args.out)
        console.print(f"wrote {out} ({', '.join(robots)})")
        return 0
    if args.log_command == "export":
        from swarm.logs.export import export
        with _value_errors_are_arguments():
            out, count, what = export(path, args.format, Path(args.out) if args.out else None,
                                      args.force)
        console.print(f"wrote {out} ({count:,} {what})")
        return 0
    if args.log_command == "serve":
        return _serve(path, args)
    if args.log_command == "diff":
        return _diff(path, args, console)
    if args.log_command == "recover":
        from swarm.logs.recover import recover
        try:
            r = recover(path, args.out)
        except ValueError as exc:
            raise ConfigError(f"--out: {exc}") from None
        state = "was complete" if r.was_complete else f"was truncated ({r.error})"
        console.print(f"{path} {state}: kept {r.messages:,} messages on {r.channels} channels "
                      f"up to t = {r.last_time_s:.2f} s; read {r.bytes_scanned:,} of "
                      f"{r.bytes_in:,} bytes; wrote {r.out}")
        return 0
    from swarm.logs.tui import LogViewer
    LogViewer(path).run()
    return 0


def _verify(path: Path, console: Console) -> int:
    """``swarm log verify``: 0 if the log holds every message world put, 1 naming the
    first one missing."""
    from swarm.logs.verify import Unverifiable, verdict_line, verify
    try:
        verdict = verify(path)
    except Unverifiable as exc:
        raise ConfigError(f"{path}: {exc}") from None
    console.print(verdict_line(path, verdict), markup=False, highlight=False, soft_wrap=True)
    return 0 if verdict.missing is None else 1


def _cat(path: Path, args: argparse.Namespace) -> int:
    from swarm.logs.cat import cat

    for flag, value in (("--start", args.start), ("--end", args.end)):
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"{flag}: must be a time >= 0 s (got {value})")
    if args.start is not None and args.end is not None and args.end < args.start:
        raise ConfigError(f"--end: {args.end} is before --start {args.start}")
    return cat(path, args.topic, args.start, args.end, args.format)


def _serve(path: Path, args: argparse.Namespace) -> int:
    from swarm.logs.serve import serve_log
    from swarm.runner.options import check_port_free, check_viewer_exposure

    check_viewer_exposure(args.host, args.insecure, "--host")
    if not (args.rate > 0 and math.isfinite(args.rate)):
        raise ConfigError(f"--rate: must be a number > 0 (got {args.rate})")
    if not 0 < args.port < 65536:
        raise ConfigError(f"--port: want 1..65535 (got {args.port})")
    check_port_free(args.host, args.port, "--port")
    with _value_errors_are_arguments():
        return serve_log(path, args.rate, args.host, args.port, args.loop)


def _diff(path: Path, args: argparse.Namespace, console: Console) -> int:
    """``swarm log diff``: exit 0 identical, 1 they differ."""
    from swarm.logs.diff import diff_runs, load_run, plot_diff, render_diff
    from swarm.logs.figure import figure_path
    from swarm.logs.reader import check_log_file

    other = check_log_file(args.other)
    with _value_errors_are_arguments():
        figure = None if args.out is None else figure_path(args.out, "-o")
        a = load_run(path)  # a damaged A: run's own guard names it
        b = reading(other, lambda: load_run(other))
        found = diff_runs(a, b)
    console.print(render_diff(found))
    if figure is not None:
        console.print(f"wrote {plot_diff(found, figure)}")
    return 0 if found.identical else 1
