"""A process's last resort: exit anyway if a shutdown step hangs.

Closing a zenoh session or stopping the Foxglove server runs native code that
can wait on peers that will never answer (a router gone, a client that stopped
reading, a machine under load). A shutdown step is therefore run under
:func:`deadline`: if it has not finished after ``seconds``, the process exits with
the code it would have had. What had to be written was written before.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager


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


def interrupt_on_sigterm() -> None:
    """Treat SIGTERM (a supervisor's stop) as Ctrl-C: KeyboardInterrupt in the main
    thread, so the same clean-up runs (logs finalised, exit code 130)."""
    signal.signal(signal.SIGTERM, _raise_interrupt)


def _raise_interrupt(_signum: int, _frame: object) -> None:
    raise KeyboardInterrupt
