"""A process's last resorts: exit anyway if a shutdown step hangs; say where it is
stuck when asked (``kill -USR1 PID``).

Closing a zenoh session or stopping the Foxglove server runs native code that
can wait on peers that will never answer (a router gone, a client that stopped
reading, a machine under load). A shutdown step is therefore run under
:func:`deadline`: if it has not finished after ``seconds``, the process exits with
the code it would have had. What had to be written was written before.

Every ``swarm`` process (the launcher, its forkserver and each node it forks, ``swarm
node``, ``swarm join``) writes the stack of each of its Python threads to its standard
error on SIGUSR1 (:func:`dump_stacks_on_signal`): a forked node's is its log
(``logs/<name>.log``); the launcher writes to ``logs/launcher.log`` once its run folder
is made, to the terminal before (:mod:`swarm.runner.stacks`). ``pids.json`` names the
launcher and the nodes it forked.
"""

from __future__ import annotations

import contextlib
import faulthandler
import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import IO, Any


@contextmanager
def deadline(seconds: float, exit_code: int, what: str) -> Iterator[None]:
    """Run the block; past ``seconds`` (wall) exit the process with ``exit_code``."""
    def give_up() -> None:
        print(f"swarm: {what} did not finish in {seconds:g} s; exiting", file=sys.stderr,
              flush=True)
        os._exit(exit_code)

    guard = threading.Timer(seconds, give_up)
    guard.daemon = True
    guard.start()
    try:
        yield
    finally:
        guard.cancel()


#: The signal on which a process of a run writes its threads' stacks to its stderr.
STACKS_SIGNAL = signal.SIGUSR1


def dump_stacks_on_signal(file: IO[Any] | int = 2) -> None:
    """On STACKS_SIGNAL write every Python thread's stack as it is now to ``file``
    (a file or a descriptor; 2: standard error, whatever it points to when the signal
    comes: a node's log once ``node_entry`` has pointed it there); the process goes on.
    faulthandler writes from the signal handler, so even a thread stuck in native code
    shows the call it is stuck in; it reads the stacks without taking locks, so a
    thread starting or ending in that moment could in rare cases crash the process
    (Python's documented limit). A process whose handler cannot be set (no standard
    error) goes on without it."""
    with contextlib.suppress(ValueError, RuntimeError, OSError):
        faulthandler.register(STACKS_SIGNAL, file=file, all_threads=True, chain=False)


def interrupt_on_sigterm() -> None:
    """Treat SIGTERM (a supervisor's stop) as Ctrl-C: KeyboardInterrupt in the main
    thread, so the same clean-up runs (logs finalised, exit code 130)."""
    signal.signal(signal.SIGTERM, _raise_interrupt)


def _raise_interrupt(_signum: int, _frame: object) -> None:
    raise KeyboardInterrupt
