"""swarm.runner.upchild: a child run to its end, stopped at its limit (SIGINT, then
SIGKILL after the grace), its last stderr line kept, its exit code told apart from a
timeout when it ended on its own at the limit."""

from __future__ import annotations

import sys

from swarm.runner.upchild import run_up_child
from tests.tiers import liveness_s

#: Long enough for Python to start and reach its first line on a loaded machine.
STARTED_S = liveness_s(5.0)


def child(body: str) -> list[str]:
    return [sys.executable, "-c", "import signal, sys, time\n" + body]


def test_a_child_that_ends_on_its_own_gives_its_code_and_last_line():
    ended = run_up_child(child("print('one', file=sys.stderr)\n"
                               "print('swarm: error: the last', file=sys.stderr)\n"
                               "sys.exit(2)"), timeout_s=liveness_s(60.0))
    assert (ended.code, ended.stopped, ended.timed_out) == (2, False, False)
    assert ended.last_line == "swarm: error: the last"


def test_a_child_that_ignores_sigint_is_killed_after_the_grace():
    ended = run_up_child(child("signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
                               "print('ignoring', file=sys.stderr, flush=True)\n"
                               "time.sleep(120)"), timeout_s=STARTED_S, grace_s=0.5)
    assert ended.stopped and ended.timed_out and ended.code == -9
    assert ended.last_line == "ignoring"


def test_a_child_that_ends_its_run_as_it_is_stopped_is_no_timeout():
    ended = run_up_child(child("try:\n    time.sleep(120)\n"
                               "except KeyboardInterrupt:\n    sys.exit(1)"),
                         timeout_s=STARTED_S)
    assert ended.stopped and ended.code == 1 and not ended.timed_out
