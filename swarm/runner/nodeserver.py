"""The forkserver that forks every node of a distributed run.

It is exec'ed (it shares nothing with the launcher, which holds a zenoh session
and must not fork), imports the node code once (:data:`PRELOAD`), and forks each
node before any session exists in it, so a node starts in milliseconds. This
module imports nothing of swarm's, so that ``swarm up`` can start the forkserver
first of all and its imports overlap the launcher's own.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.context
import multiprocessing.forkserver
import multiprocessing.util
import os
import shutil
import sys
import tempfile
from collections.abc import Sequence

#: What the forkserver imports once, so that every node it forks starts warm.
PRELOAD = ["swarm.nodes.forkserver_guard", "swarm.nodes.main", "swarm.nodes.world",
           "swarm.nodes.controller",
           "swarm.nodes.planner", "swarm.nodes.recorder", "swarm.model.controllers",
           "swarm.config"]

#: Where the forkserver finds the launcher's pid, the parent it must not outlive
#: (``swarm.nodes.forkserver_guard.LAUNCHER_PID_ENV``; not imported from there, which
#: would run the guard here).
LAUNCHER_PID_ENV = "SWARM_LAUNCHER_PID"
#: Where the forkserver finds its own folder, to remove it if the launcher is killed
#: (``swarm.nodes.forkserver_guard.FOLDER_ENV``).
FOLDER_ENV = "SWARM_FORKSERVER_DIR"

#: ``swarm.cli``'s exit for bad input (not imported: this module imports nothing of swarm's).
EXIT_USAGE = 2
#: The longest path a Unix socket may have (Linux's ``sun_path``, its NUL excluded).
UNIX_PATH_MAX = 107
#: What multiprocessing adds to the temporary folder for the forkserver's socket
#: (``/pymp-XXXXXXXX/listener-XXXXXXXX``), with room to spare.
SOCKET_NAME_BYTES = 40
#: Where the socket goes when ``TMPDIR`` is too long for one.
SHORT_TEMP_DIR = "/tmp"

_context: multiprocessing.context.ForkServerContext | None = None


class TempDirTooLong(RuntimeError):
    """``TMPDIR`` (and the fallback) cannot hold the forkserver's socket: one line."""


def socket_temp_dir(temp_dir: str, fallback: str = SHORT_TEMP_DIR) -> str:
    """The folder for multiprocessing's temporary folder (the forkserver's socket in
    it): ``temp_dir`` (``tempfile.gettempdir()``) if a socket path fits under it, else
    ``fallback`` if that is a writable folder; else :class:`TempDirTooLong`."""
    def fits(folder: str) -> bool:
        return len(os.fsencode(folder)) + SOCKET_NAME_BYTES <= UNIX_PATH_MAX
    if fits(temp_dir):
        return temp_dir
    if fits(fallback) and os.path.isdir(fallback) and os.access(fallback, os.W_OK | os.X_OK):
        return fallback
    raise TempDirTooLong(
        f"TMPDIR: {temp_dir!r} is too long for the forkserver's Unix socket "
        f"({len(os.fsencode(temp_dir))} bytes; at most "
        f"{UNIX_PATH_MAX - SOCKET_NAME_BYTES}), and {fallback} is not writable: "
        "set TMPDIR to a shorter folder")


def _private_temp_dir() -> str:
    """multiprocessing's temporary folder of this process, made under a folder a Unix
    socket path fits in (:func:`socket_temp_dir`); made once, then cached by it."""
    saved = tempfile.tempdir
    tempfile.tempdir = socket_temp_dir(tempfile.gettempdir())
    try:
        return multiprocessing.util.get_temp_dir()
    finally:
        tempfile.tempdir = saved


def node_context() -> multiprocessing.context.ForkServerContext:
    """The forkserver context, its node code preloaded (made once per launcher)."""
    global _context
    if _context is None:
        os.environ[LAUNCHER_PID_ENV] = str(os.getpid())  # the forkserver inherits it
        os.environ[FOLDER_ENV] = _private_temp_dir()  # its socket's folder
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
        _context = ctx
    return _context


def wanted(argv: Sequence[str]) -> bool:
    """Whether the command line ``argv`` (without the program) is a distributed
    ``swarm up``, whose nodes the forkserver forks (``--in-process`` or any prefix
    of it that argparse would take: none)."""
    return argv[:1] == ["up"] and not any(
        len(arg) > 2 and "--in-process".startswith(arg) for arg in argv[1:])


def start_node_server() -> None:
    """Start the forkserver now, without waiting for it: it imports the node code
    (≈ 0.4 s of CPU) on the other core while the launcher imports its own, reads the
    config and opens its router; the first node forked waits only for what is left.

    A ``TMPDIR`` too long for its socket (and no writable ``/tmp``) ends this process
    here, before anything was made: one line, exit 2 (``swarm.cli``'s usage exit)."""
    try:
        node_context()
    except TempDirTooLong as exc:
        sys.stderr.write(f"swarm: error: {exc}\n")
        sys.stderr.flush()
        os._exit(EXIT_USAGE)
    multiprocessing.forkserver.ensure_running()


def remove_node_server_files() -> None:
    """Remove multiprocessing's temporary folder of this process (the forkserver's
    socket), if a forkserver was started: its own clean-up runs at interpreter exit,
    which ``swarm`` skips (``os._exit``), and every run left a ``pymp-*`` folder."""
    if _context is not None:
        shutil.rmtree(multiprocessing.util.get_temp_dir(), ignore_errors=True)
