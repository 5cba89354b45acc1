"""A process's last resorts: exit anyway if a shutdown step hangs; say where it is
stuck when asked (``kill -USR1 PID``).

Closing a zenoh session or stopping the Foxglove server runs native code that
can wait on peers that will never answer (a router gone, a client that stopped
reading, a machine under load). A shutdown step is therefore run under
:func:`deadline`: if it has not finished after ``seconds``, the process exits with
the code it would have had. What had to be written was written before.

Every process of a run (the launcher, its forkserver, each node; ``swarm node`` and
``swarm join``) writes the stack of each of its Python threads to its standard error
on SIGUSR1 (:func:`dump_stacks_on_signal`): a node's is its log
(``logs/<name>.log``); the launcher writes to ``logs/launcher.log`` once its run folder
is made, to the terminal before (:mod:`swarm.runner.stacks`). ``pids.json`` names them.
"""

from __future__ import annotations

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


def dump_stacks_on_signal(file: IO[Any] | None = None) -> None:
    """On STACKS_SIGNAL write every Python thread's stack as it is now to ``file``
    (None: standard error; faulthandler: from the signal handler, so even a thread
    stuck in native code shows the call it is stuck in); the process goes on. Call it
    again after standard error is pointed elsewhere (a node's log): the handler writes
    to the descriptor it was given."""
    faulthandler.register(STACKS_SIGNAL, file=sys.stderr if file is None else file,
                          all_threads=True, chain=False)


def interrupt_on_sigterm() -> None:
    """Treat SIGTERM (a supervisor's stop) as Ctrl-C: KeyboardInterrupt in the main
    thread, so the same clean-up runs (logs finalised, exit code 130)."""
    signal.signal(signal.SIGTERM, _raise_interrupt)


def _raise_interrupt(_signum: int, _frame: object) -> None:
    raise KeyboardInterrupt
