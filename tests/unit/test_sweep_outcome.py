"""What a sweep's row says of a finished ``swarm up`` child (swarm.runner.sweep.execute):
a run's own outcome only with its result.json, else the child's words."""

from __future__ import annotations

from swarm.runner.sweep.execute import NO_RESULT, child_outcome
from swarm.runner.upchild import UpExit


def ended(code: int, last: str = "", stopped: bool = False) -> UpExit:
    return UpExit(code, stopped, 4242, last)


def test_a_run_that_ran_to_the_end_is_its_own_outcome():
    assert child_outcome(ended(0), has_result=True) == (0, None)
    assert child_outcome(ended(1), has_result=True) == (1, None)


def test_an_exit_of_a_runs_outcome_without_its_result_is_no_result_and_says_why():
    """Seen once in a loaded suite: a sweep's run exited 1 with no run folder at all, and
    the sweep reported a run that did not converge, exit 0, its words lost."""
    code, said = child_outcome(ended(1, "RuntimeError: boom"), has_result=False)
    assert code == NO_RESULT
    assert said == "exit 1 without a result.json: RuntimeError: boom"
    assert child_outcome(ended(0, stopped=True), has_result=False) == (
        NO_RESULT, "exit 0 without a result.json: (nothing on stderr)")


def test_any_other_exit_is_kept_with_its_last_line():
    assert child_outcome(ended(2, "swarm: error: bad"), has_result=False) == (
        2, "swarm: error: bad")
