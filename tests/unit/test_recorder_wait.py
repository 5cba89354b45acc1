"""A recorder still logging when the run is over: the launcher waits for it (as long
again as the run took, EXIT_GRACE_S at least) and, if it must stop it, says the log is
incomplete (``recorder_stopped``; ``mcap_complete`` false) instead of calling it whole."""

from __future__ import annotations

from types import SimpleNamespace

from swarm.runner.distributed import wait_for_the_log
from swarm.runner.outputs import recorder_exit
from swarm.runner.supervisor import EXIT_GRACE_S


class Recorder:
    """The part of a Swarm the wait uses: a recorder that ends within ``ends_in`` s."""

    def __init__(self, ends_in: float) -> None:
        self.ends_in = ends_in
        self.asked: list[float] = []

    def wait_recorder(self, timeout: float) -> bool:
        self.asked.append(timeout)
        return self.ends_in <= timeout


def launcher() -> SimpleNamespace:
    return SimpleNamespace(events=[], view=SimpleNamespace(t=42.5))


def test_a_recorder_that_ends_in_time_leaves_no_event():
    swarm, run = Recorder(ends_in=3.0), launcher()
    wait_for_the_log(swarm, run, run_wall_s=2.0)
    assert swarm.asked == [EXIT_GRACE_S]
    assert run.events == [] and recorder_exit(run.events) is None


def test_a_long_run_gives_its_recorder_as_long_again():
    swarm, run = Recorder(ends_in=50.0), launcher()
    wait_for_the_log(swarm, run, run_wall_s=60.0)
    assert swarm.asked == [60.0] and run.events == []


def test_a_recorder_still_logging_is_named_and_the_log_is_not_whole():
    swarm, run = Recorder(ends_in=30.0), launcher()
    wait_for_the_log(swarm, run, run_wall_s=2.0)
    [event] = run.events
    assert {k: event[k] for k in ("kind", "t", "waited_s")} == {
        "kind": "recorder_stopped", "t": 42.5, "waited_s": EXIT_GRACE_S}
    assert recorder_exit(run.events) is event


def test_a_dead_recorder_is_still_its_process_exit():
    events = [{"kind": "process_exit", "process": "f1", "exit_code": -9, "t": 1.0},
              {"kind": "process_exit", "process": "recorder", "exit_code": -9, "t": 2.0}]
    assert recorder_exit(events) is events[1]
