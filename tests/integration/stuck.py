"""Where the processes of a run that did not end are stuck: each is asked for its
threads' stacks (``kill -USR1``, :func:`swarm.process.dump_stacks_on_signal`) and
each thread is summed up in a line, for the failure of the test that waited on it.

A hung ``swarm up`` in CI leaves nothing else behind: its run folder is the test's
temporary one, and CI shows the end of pytest's output, not the files.
"""

from __future__ import annotations

import contextlib
import os
import re
import time
from pathlib import Path

from swarm.process import STACKS_SIGNAL
from swarm.runner.stacks import ANSWER_POLL_S, STACKS_WAIT_S, ask_for_stacks, catches_signal
from swarm.runner.supervisor import file_size
from tests.tiers import liveness_s

#: The frames of a thread's stack kept in its line, innermost first.
FRAMES_SHOWN = 4
#: Frames that say nothing of where a thread is: Python's threading machinery.
_MACHINERY = ("threading.py",)
#: A thread's innermost frame that is every process's idle thread: the signal thread.
_IDLE = ("sigwait (signal.py",)

_THREAD = re.compile(r"^(?:Current thread|Thread) (0x[0-9a-f]+)")
_FRAME = re.compile(r'^\s+File "(?P<file>[^"]+)", line (?P<line>\d+) in (?P<func>\S+)')


def summarise_stacks(text: str) -> list[str]:
    """One line per thread of faulthandler's ``text`` that is at something (not one
    only inside Python's threading machinery, not the signal thread), the main
    thread first (faulthandler writes it last), each once: its innermost frames,
    ``func (file:line) < caller (file:line) …``, and ``× n`` for n threads alike."""
    threads: list[list[str]] = []
    for line in text.splitlines():
        if _THREAD.match(line):
            threads.append([])
        elif threads and (m := _FRAME.match(line)):
            name = Path(m["file"]).name
            if name not in _MACHINERY:
                threads[-1].append(f"{m['func']} ({name}:{m['line']})")
    lines = [" < ".join(frames[:FRAMES_SHOWN]) for frames in reversed(threads)
             if frames and not frames[0].startswith(_IDLE)]
    counts = {line: lines.count(line) for line in lines}
    return [line if n == 1 else f"{line} × {n}" for line, n in counts.items()]


def _state(pid: int) -> str:
    """The kernel's state letter of ``pid`` (R, S, D, Z…), or "gone"."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return "gone"


def _read_from(path: Path, offset: int) -> str:
    try:
        with path.open("rb") as f:
            f.seek(max(offset, 0))
            return f.read().decode("utf-8", "replace")
    except OSError:
        return ""


def _process_lines(name: str, pid: int | None, text: str) -> list[str]:
    head = f"{name}:" if pid is None else f"{name} (pid {pid}, state {_state(pid)}):"
    stacks = summarise_stacks(text)
    return [head, *(f"  {thread}" for thread in stacks)] if stacks else \
        [head, "  (no stacks)" if not any(map(_THREAD.match, text.splitlines()))
         else "  (every thread idle)"]


def _wait_to_grow(path: Path, size: int) -> None:
    """Until ``path`` is larger than ``size`` bytes, liveness_s(STACKS_WAIT_S) at most."""
    deadline = time.monotonic() + liveness_s(STACKS_WAIT_S)
    while file_size(path) <= size and time.monotonic() < deadline:
        time.sleep(ANSWER_POLL_S)


def stuck_report(out_dir: Path | None, launcher_pid: int,
                 launcher_stderr: Path | None = None) -> str:
    """Every process of the run (the launcher and those of ``out_dir``'s ``pids.json``)
    asked for its stacks (:func:`swarm.runner.stacks.ask_for_stacks`), then a line per
    process (its state) and per thread. A launcher without its run folder yet writes
    its stacks to ``launcher_stderr`` (None: a pipe, not read here)."""
    if launcher_stderr is None and out_dir is None:
        return "(no run folder: nothing to read)"
    stderr_at = launcher_stderr.stat().st_size if launcher_stderr and launcher_stderr.exists() \
        else 0
    if out_dir is None:
        if catches_signal(launcher_pid, STACKS_SIGNAL):
            with contextlib.suppress(ProcessLookupError):
                os.kill(launcher_pid, STACKS_SIGNAL)
            _wait_to_grow(launcher_stderr, stderr_at)  # type: ignore[arg-type]
        asked = {}
    else:
        asked = ask_for_stacks(out_dir, launcher_pid, wait_s=liveness_s(STACKS_WAIT_S))
        if launcher_stderr is not None and "launcher" in asked and \
                not asked["launcher"].log.exists():  # no run folder yet: its stderr
            _wait_to_grow(launcher_stderr, stderr_at)
    lines = []
    if launcher_stderr is not None and ("launcher" not in asked or not _read_from(
            asked["launcher"].log, asked["launcher"].offset)):
        lines += _process_lines("launcher", launcher_pid, _read_from(launcher_stderr, stderr_at))
    for name, one in asked.items():
        text = _read_from(one.log, one.offset)
        if name != "launcher" or text:
            lines += _process_lines(name, one.pid, text)
    return "\n".join(lines)


def stacks_in_logs(out_dir: Path) -> str:
    """The stacks the processes of the run in ``out_dir`` wrote to their logs (a run
    that :func:`swarm.run` stopped at its ``timeout_s`` asked them first): a line per
    process, then per thread."""
    lines = []
    for log in sorted((out_dir / "logs").glob("*.log")):
        lines += _process_lines(log.stem, None, log.read_text(errors="replace"))
    return "\n".join(lines)


def by_process(report: str) -> dict[str, str]:
    """A report's lines by process name (``f1``): its head line, then its threads."""
    blocks: dict[str, str] = {}
    name = ""
    for line in report.splitlines():
        if not line.startswith("  "):
            name = line.split(" ", 1)[0].removesuffix(":")
        blocks[name] = blocks.get(name, "") + line + "\n"
    return blocks
