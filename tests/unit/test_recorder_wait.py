"""A recorder still logging when the run is over: the launcher waits for it as long
again as the run took, and on while its log grows (a recorder at work closes a chunk
every simulated second) and, if it must stop it (its log still for LOG_STALL_S past
that, or RECORDER_WAIT_FACTOR times it gone by), says the log is incomplete
(``recorder_stopped``; ``mcap_complete`` false) instead of calling it whole."""

from __future__ import annotations

from types import SimpleNamespace

from swarm.runner.distributed import wait_for_the_log
from swarm.runner.outputs import recorder_exit
from swarm.runner.supervisor import (
    EXIT_GRACE_S,
    LOG_STALL_S,
    RECORDER_WAIT_FACTOR,
    wait_while_growing,
)


class Process:
    """A process on a fake clock: it ends at ``ends_at`` s (never if None); its output
    grows by one byte at each of ``grows_at`` (s)."""

    def __init__(self, ends_at: float | None, grows_at: list[float]) -> None:
        self.now = 0.0
        self.ends_at, self.grows_at = ends_at, grows_at

    def clock(self) -> float:
        return self.now

    def ended_within(self, timeout: float) -> bool:
        if self.ends_at is not None and self.now + timeout >= self.ends_at:
            self.now = max(self.now, self.ends_at)
            return True
        self.now += timeout
        return False

    def size(self) -> int:
        return sum(t <= self.now for t in self.grows_at)

    def wait(self, stall_s: float = LOG_STALL_S, cap_s: float = 1_000.0,
             floor_s: float = 0.0) -> bool:
        return wait_while_growing(self.ended_within, self.size, stall_s, cap_s, floor_s,
                                  clock=self.clock)


def test_a_recorder_that_ends_soon_is_waited_for():
    p = Process(ends_at=3.0, grows_at=[])
    assert p.wait() and p.now == 3.0


def test_a_recorder_whose_log_grows_is_waited_for_past_the_stall_time():
    """It logs a chunk every 15 s (a third of the run's pace on a loaded machine, and
    slower): 80 s in all, four times LOG_STALL_S, and its log is whole."""
    p = Process(ends_at=80.0, grows_at=[15.0, 30.0, 45.0, 60.0, 75.0])
    assert p.wait() and p.now == 80.0


def test_a_recorder_whose_log_stopped_growing_is_stopped_after_the_stall_time():
    p = Process(ends_at=None, grows_at=[5.0])
    assert not p.wait()
    assert 5.0 + LOG_STALL_S <= p.now < 5.0 + LOG_STALL_S + 0.5


def test_a_recorder_is_never_stopped_before_the_floor_however_still_its_log():
    """As long again as the run took, as before the log's growth was watched: a recorder
    whose log was still for 25 s (it had nothing in) and then went on ends whole."""
    p = Process(ends_at=40.0, grows_at=[30.0])
    assert p.wait(floor_s=35.0) and p.now == 40.0
    q = Process(ends_at=None, grows_at=[])
    assert not q.wait(floor_s=35.0)
    assert 35.0 <= q.now < 35.5  # still past the floor, and LOG_STALL_S still: stopped


def test_a_recorder_that_logs_on_and_on_is_stopped_at_the_cap():
    p = Process(ends_at=None, grows_at=[float(t) for t in range(1, 500)])
    assert not p.wait(cap_s=120.0)
    assert 120.0 <= p.now < 120.5


class Recorder:
    """The part of a Swarm the wait uses: a recorder that ends, or not."""

    def __init__(self, ends: bool) -> None:
        self.ends = ends
        self.caps: list[tuple[float, float]] = []

    def wait_recorder(self, log, floor_s: float, cap_s: float) -> bool:
        self.caps.append((floor_s, cap_s))
        return self.ends


def launcher() -> SimpleNamespace:
    return SimpleNamespace(events=[], view=SimpleNamespace(t=42.5))


def test_a_recorder_that_ends_leaves_no_event():
    swarm, run = Recorder(ends=True), launcher()
    wait_for_the_log(swarm, run, run_wall_s=2.0, log=None)
    assert swarm.caps == [(EXIT_GRACE_S, RECORDER_WAIT_FACTOR * EXIT_GRACE_S)]
    assert run.events == [] and recorder_exit(run.events) is None


def test_a_long_run_caps_its_recorder_by_its_own_wall_time():
    swarm, run = Recorder(ends=True), launcher()
    wait_for_the_log(swarm, run, run_wall_s=60.0, log=None)
    assert swarm.caps == [(60.0, RECORDER_WAIT_FACTOR * 60.0)] and run.events == []


def test_a_recorder_stopped_still_logging_is_named_and_the_log_is_not_whole():
    swarm, run = Recorder(ends=False), launcher()
    wait_for_the_log(swarm, run, run_wall_s=2.0, log=None)
    [event] = run.events
    assert {k: event[k] for k in ("kind", "t")} == {"kind": "recorder_stopped", "t": 42.5}
    assert event["waited_s"] >= 0.0
    assert recorder_exit(run.events) is event


def test_a_dead_recorder_is_still_its_process_exit():
    events = [{"kind": "process_exit", "process": "f1", "exit_code": -9, "t": 1.0},
              {"kind": "process_exit", "process": "recorder", "exit_code": -9, "t": 2.0}]
    assert recorder_exit(events) is events[1]


def test_a_recorder_whose_session_was_lost_mid_run_has_no_whole_log():
    """World's leave of the recorder's token: the router dropped its session (frozen
    longer than the lease); it came back and logged the end, with a gap before."""
    events = [{"kind": "leave", "robot": "f2", "t": 3.0},
              {"kind": "leave", "token": "planner/planner", "t": 4.0},
              {"kind": "leave", "token": "recorder/recorder", "t": 44.05}]
    assert recorder_exit(events) is events[2]
    assert recorder_exit(events[:2]) is None


def test_a_killed_recorder_is_its_exit_though_worlds_leave_came_first():
    """World's leave of a killed recorder's token often reaches the launcher before the
    exit status does (it comes through the forkserver)."""
    events = [{"kind": "leave", "token": "recorder/recorder", "t": 9.9},
              {"kind": "process_exit", "process": "recorder", "exit_code": -9, "t": 10.0},
              {"kind": "recorder_stopped", "t": 20.0, "waited_s": 20.0}]
    assert recorder_exit(events) is events[1]
    assert recorder_exit([events[2], events[0]]) is events[0]  # the cause, not the stop
