"""Files written so that nobody ever sees them half-written (temporary file, then rename),
and the run folders, which are the user's alone."""

from __future__ import annotations

import errno
import json
import os
import secrets
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: The mode a new file is asked for; the process's umask takes its bits off (022: 0644),
#: as for any file a program opens for writing. A run's processes write under
#: :data:`RUN_UMASK`, so what they write is 0600 (:func:`private_run_files`).
NEW_FILE_MODE = 0o666
#: The umask of ``swarm up`` and of every node it starts: a run folder (0700) and each
#: of its files (0600) are the user's alone, whatever the user's own umask. A run's
#: files hold its endpoints (``run.json``), its log and, with ``--secure``, keys:
#: docs/security.md.
RUN_UMASK = 0o077
RUN_FOLDER_MODE = 0o700


def private_run_files() -> int:
    """From now on this process makes what it writes private (:data:`RUN_UMASK`): the
    mode of every file and folder it makes, whoever opens it (the MCAP writer, a node's
    log, :func:`write_text_atomic`), loses its group and other bits. Returns the umask
    it had (to give back with ``os.umask``)."""
    return os.umask(RUN_UMASK)


def make_run_folder(path: Path) -> None:
    """Make the run folder ``path`` (and the folders above it that are missing), mode
    0700 whatever the umask; a folder that is there already (``--force``, an empty
    one of the user's) is made 0700 too."""
    old = os.umask(RUN_UMASK)
    try:
        path.mkdir(parents=True, exist_ok=True)
    finally:
        os.umask(old)
    os.chmod(path, RUN_FOLDER_MODE)


def write_text_atomic(path: Path, text: str) -> None:
    """Write via a temporary file and rename, so no half-written file is seen; the
    file gets the user's usual permissions."""
    make_parent_folder(path)
    while True:
        tmp = path.parent / f".{path.name}.{secrets.token_hex(4)}.tmp"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, NEW_FILE_MODE)
        except FileExistsError:
            continue  # another writer's temporary name: draw again
        break
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def make_parent_folder(path: Path) -> None:
    """Make the folder ``path`` goes into; for a path that is a folder already, or
    under a file, an :class:`OSError` that names it (not mkdir's "File exists" for a
    file met on the way)."""
    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, "is a folder, not a file", str(path))
    _make_folder_of(path)


def _make_folder_of(path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        in_way = next((p for p in reversed(path.parents) if p.exists() and not p.is_dir()),
                      path.parent)  # else a dangling link on the way
        raise NotADirectoryError(errno.ENOTDIR, "is a file, not a folder",
                                 str(in_way)) from None


def write_json_atomic(path: Path, data: Any) -> None:
    """:func:`write_text_atomic` of ``data`` as indented JSON."""
    write_text_atomic(path, json.dumps(data, indent=2) + "\n")


def write_file_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """``write(tmp)`` writes the file at a temporary sibling of ``path``, which is then
    renamed to ``path``: for a writer that takes a path (a Parquet library), as
    :func:`write_text_atomic` is for text. A failed write leaves nothing behind."""
    make_parent_folder(path)
    tmp = path.parent / f".{path.name}.{secrets.token_hex(4)}.tmp"
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_folder_atomic(path: Path, write: Callable[[Path], None],
                        replace: bool = False) -> None:
    """``write(folder)`` makes the folder ``folder`` (which does not exist yet) inside a
    temporary sibling of ``path``; it is renamed to ``path`` once complete, so no
    half-written folder is ever seen at ``path``. An existing ``path`` is replaced
    only if ``replace`` (the caller has checked it may go), else FileExistsError.
    The folder keeps the name ``path`` has, for writers that name files after it."""
    _make_folder_of(path)
    if path.exists() and not path.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, "is a file, not a folder", str(path))
    if path.exists() and not replace:
        raise FileExistsError(errno.EEXIST, "exists", str(path))
    work = path.parent / f".{path.name}.{secrets.token_hex(4)}.tmp"
    work.mkdir()
    try:
        write(work / path.name)
        if path.exists():
            os.rename(path, work / ".old")
        os.rename(work / path.name, path)
    finally:
        shutil.rmtree(work)
