"""Snapshots: run to tick k, snapshot, restore into fresh objects, run on: the same run.

A run with faults (latency, jitter, loss, a burst), pose and actuator noise and a
scheduled join is run once in process with a snapshot at every tick; for a tick k
drawn by hypothesis, a lockstep and controllers restored from the messages of tick k
(through msgpack, as the bus and the log carry them) run on, and every message they
put from tick k on is the uninterrupted run's, byte for byte, ``done`` included.
"""

from __future__ import annotations

import functools
import math

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarm.bus.codec import decode, state_msgs
from swarm.bus.messages import Rejected, decode_clock, decode_state_part, join_state
from swarm.config import load_config, to_scenario, with_law, with_overrides
from swarm.logs.snapshots import RunSnapshot
from swarm.model.joiners import JOINER_STALLS, Joiners
from swarm.model.lockstep import Lockstep
from swarm.model.scenario import Slot
from swarm.model.snapshot import SNAPSHOT_VERSION, SnapshotError
from swarm.runner.fork import fork_in_process
from swarm.runner.inprocess import run_in_process
from tests.conftest import CONFIGS

JOIN = {"at": 4.0, "join": {"id": "late", "start": [-2.5, 3.5, 0.0], "d": 2.5, "phi": -0.5236}}
LAWS = ("apf", "lphi", "consensus")


def scenario(law: str, every_s: float = 0.05):
    """exp7 for 12 s with every fault and noise there is, a join, a snapshot each tick."""
    cfg = load_config(CONFIGS / "exp7.toml")
    cfg = with_law(cfg, None if law == "apf" else law)
    cfg = with_overrides(cfg, {
        "sim.max_time_s": 12.0, "sim.seed": 7, "log.snapshot_every_s": every_s,
        "faults.latency_s": 0.1, "faults.jitter_s": 0.04, "faults.dropout": 0.1,
        "faults.links.leader->world.burst": {"p": 0.05, "r": 0.3},
        "noise.pose_sigma_m": 0.01, "noise.heading_sigma_rad": 0.01,
        "noise.v_sigma_mps": 0.01, "noise.omega_sigma_radps": 0.01,
        "events": [JOIN]})
    return to_scenario(cfg), cfg.sim.seed


@functools.cache
def original(law: str) -> tuple[list[tuple[str, bytes]], object]:
    """Every message of the uninterrupted run, in order, and its scenario and seed."""
    sc, seed = scenario(law)
    out: list[tuple[str, bytes]] = []
    run_in_process(sc, seed, keep_trajectory=False, sink=lambda k, _t, d: out.append((k, d)))
    return out, (sc, seed)


def tick_of(leaf: str, data: bytes) -> int | None:
    return None if leaf.startswith("path/") else decode(data).get("tick")


def snapshot_at(messages: list[tuple[str, bytes]], tick: int) -> RunSnapshot:
    """What a log's reader makes of the snapshot of ``tick`` (swarm.logs.snapshots)."""
    parts: dict[str, list] = {}
    clocks = {}
    path = path_payload = None
    for leaf, data in messages:
        if leaf.startswith("state/"):
            part = decode_state_part(data, leaf.split("/")[1])
            if part.tick == tick:
                parts.setdefault(part.owner, []).append(part)
        elif leaf == "clock":
            clock = decode_clock(data)
            clocks[clock.tick] = clock.poses
        elif leaf == "path/leader":
            path_payload = data
            path = [tuple(p) for p in decode(data)["points"]]
    states = {owner: join_state(p).state for owner, p in parts.items()}
    world = states.pop("world")
    return RunSnapshot("r", tick, 0.0, world, states, clocks, {}, {}, path, path_payload,
                       -1, ["world", *states])


def from_tick(messages, tick):
    return sorted((leaf, data) for leaf, data in messages
                  if leaf == "event/done" or ((tick_of(leaf, data) or 0) >= tick
                                              and leaf != "event/start"))


@pytest.mark.parametrize("law", LAWS)
@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(fraction=st.floats(0.0, 1.0))
def test_a_restored_run_goes_on_as_the_run_did(law, fraction):
    messages, (sc, seed) = original(law)
    last = max(tick_of(k, d) or 0 for k, d in messages if k == "clock")
    tick = round(fraction * last)
    snap = snapshot_at(messages, tick)
    forked: list[tuple[str, bytes]] = []
    fork_in_process(sc, seed, snap, sink=lambda k, _t, d: forked.append((k, d)))
    assert from_tick(forked, tick) == from_tick(messages, tick)


def test_the_fork_puts_the_same_snapshot_it_was_restored_from():
    messages, (sc, seed) = original("apf")
    snap = snapshot_at(messages, 100)
    forked: list[tuple[str, bytes]] = []
    fork_in_process(sc, seed, snap, sink=lambda k, _t, d: forked.append((k, d)))
    first = next(d for k, d in forked if k == "state/world")
    assert first in [d for k, d in messages if k == "state/world"]
    assert not [k for k, _ in forked if k == "event/start"]


def world_state(tick: int = 60) -> dict:
    messages, _ = original("apf")
    return msgpack.unpackb(msgpack.packb(snapshot_at(messages, tick).world))


def test_a_newer_snapshot_is_refused_by_its_number():
    sc, seed = scenario("apf")
    state = world_state()
    state["version"] = SNAPSHOT_VERSION + 1
    with pytest.raises(SnapshotError, match="newer than this release reads"):
        Lockstep.restored(sc, seed, state)


@pytest.mark.parametrize(("path", "value", "field"), [
    (("world", "poses", 0, 1), "x", "world.world.poses[0][1]"),
    (("world", "min_separation_m"), float("nan"), "world.world.min_separation_m"),
    (("links", 0, 1, "inbox", "link", "queue"), [[1, 0.0, 0.0, "cmd"]],
     "world.links[0][1].inbox.link.queue[0][3]"),
    (("metrics", 0), ["leader", 0], "world.metrics[0]"),
    (("counts",), [["clock", -1]], "world.counts[0][1]"),
    (("tick",), 3, "world.tick"),
    # a note with a position: written into world's poses it would move the robot there
    (("notes",), [["f1", {"cmd_tick": 3, "x": 5.0}]], "world.notes[0][1].x"),
    (("notes",), [["f1", {"cmd_tick": 3, "theta": 0.0, "stale": True}]],
     "world.notes[0][1].theta"),
    # each field of the kind world writes: a long value would make world's first poses
    # longer than its bound (a low-latency link breaks on an oversized message)
    (("notes",), [["f1", {"cmd_tick": "x" * 40_000}]], "world.notes[0][1].cmd_tick"),
    (("notes",), [["f1", {"cmd_tick": -2}]], "world.notes[0][1].cmd_tick"),
    (("notes",), [["f1", {"stale": 1}]], "world.notes[0][1].stale"),
    (("notes",), [["f1", {"parked": [True] * 9_000}]], "world.notes[0][1].parked"),
    (("notes",), [["f1", {"cmd_rx": {"dropped": True, "delay": 0.1, "why": "x"}}]],
     "world.notes[0][1].cmd_rx.why"),
    (("notes",), [["f1", {"cmd_rx": {"dropped": "yes", "delay": 0.1}}]],
     "world.notes[0][1].cmd_rx.dropped"),
    (("notes",), [["f1", {"cmd_rx": {"dropped": False, "delay": -0.1}}]],
     "world.notes[0][1].cmd_rx.delay"),
    (("notes",), [["f1", {"cmd_rx": [True, 0.1]}]], "world.notes[0][1].cmd_rx"),
    # of a tick before the snapshot's (60): a later one was refused on the bus in every
    # poses, and a command of it taken for the newest until then
    (("notes",), [["f1", {"cmd_tick": 60}]], "world.notes[0][1].cmd_tick"),
    (("notes",), [["f1", {"cmd_rx": {"dropped": False, "delay": 1}}]],
     "world.notes[0][1].cmd_rx.delay"),
    (("links", 0, 1, "inbox", "latest"), [60, 3.0, 3.0, [0.3, 0.0]],
     "world.links[0][1].inbox.latest[0]"),
    (("links", 0, 1, "inbox", "link", "queue"), [[61, 3.0, 3.1, [0.3, 0.0]]],
     "world.links[0][1].inbox.link.queue[0][0]"),
    # world's rules for robots added by hand: a count past the budget, a robot stalled
    # or given up on that no spawn added, a given-up one with stalls to spare
    (("joiners", "stalls"), [["late", 4]], "world.joiners.stalls[0][0]"),
    (("joiners",), {"added": ["j1"], "stalls": [["j1", 4]], "given_up": []},
     "world.joiners.stalls[0][1]"),
    (("joiners",), {"added": ["j1"], "stalls": [["j1", 2]], "given_up": ["j1"]},
     "world.joiners.given_up[0]"),
    (("joiners",), {"added": [7], "stalls": [], "given_up": []}, "world.joiners.added[0]"),
    (("joiners",), {"added": ["j1"], "stalls": [["j1", 3]], "given_up": []},
     "world.joiners.stalls[0][1]"),
    (("joiners",), {"added": ["j1"], "stalls": [], "given_up": ["j2"]},
     "world.joiners.given_up[0]"),
    # held to the rest of world's snapshot: a robot of the config is no joiner (a
    # crafted log had a follower given up on for good), one added is in the world,
    # and every robot parked apart was added by hand
    (("joiners", "added"), ["f1"], "world.joiners.added[0]"),
    (("joiners", "added"), ["ghost"], "world.joiners.added[0]"),
    (("unannounced",), ["f1"], "world.unannounced[0]"),
    (("joiners",), None, "world.joiners"),
])
def test_a_broken_field_is_named(path, value, field):
    sc, seed = scenario("apf")
    state = world_state()
    node = state
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    with pytest.raises(SnapshotError) as err:
        Lockstep.restored(sc, seed, state)
    assert err.value.field == field


def test_world_s_rules_for_robots_added_by_hand_go_into_its_snapshot_and_come_back():
    """A fork goes on under the rules its parent had reached: a robot given up on is not
    driven again, a joiner's stalls stay counted (the in-process run has no hand joins:
    its snapshot holds them empty)."""
    sc, seed = scenario("apf")
    state = world_state()
    assert state["joiners"] == {"added": [], "stalls": [], "given_up": []}
    lockstep = Lockstep.restored(sc, seed, state)
    joiners = lockstep.joiners
    for robot, y in (("j1", 10.0), ("j2", 9.0)):  # far from the others' way
        lockstep.spawn(robot, (8.0, y, 0.0), Slot(3.0, 0.5, "leader"))
        joiners.added.add(robot)
    lockstep.begin_tick()  # the spawns join
    for _ in range(JOINER_STALLS):
        joiners.stalled("j1")
    assert lockstep.park_joiner("j1")  # (world's node parks it so)
    joiners.stalled("j2")
    state = msgpack.unpackb(msgpack.packb(lockstep.snapshot()))
    assert state["joiners"] == {"added": ["j1", "j2"], "stalls": [["j1", JOINER_STALLS],
                                                                  ["j2", 1]],
                                "given_up": ["j1"]}
    back = Lockstep.restored(sc, seed, state).joiners
    assert back == joiners
    assert back.given_up_reason("j1") is not None and back.given_up_reason("j2") is None
    assert [back.stalled("j2") for _ in range(JOINER_STALLS - 1)] == [False, True]
    # layout 1 held none: the robots added by hand are world's that the config does
    # not name, their stalls lost
    state["version"] = 1
    del state["joiners"]
    assert Lockstep.restored(sc, seed, state).joiners == Joiners(added={"j1", "j2"})


def test_a_snapshot_of_layout_1_is_read_without_joiners():
    """A log of the release before world's snapshot held them still forks."""
    sc, seed = scenario("apf")
    state = world_state()
    state["version"] = 1
    del state["joiners"]
    assert Lockstep.restored(sc, seed, state).joiners == Joiners()
    state["version"] = 0
    with pytest.raises(SnapshotError, match="layout 0, this release reads 1, 2"):
        Lockstep.restored(sc, seed, state)


def test_a_controller_refuses_another_robots_state_and_a_clock_not_at_hand():
    messages, (sc, seed) = original("apf")
    snap = snapshot_at(messages, 60)
    from swarm.model.runtime import follower_observer
    f1 = follower_observer(sc, "f1", seed)
    with pytest.raises(SnapshotError, match="'f2', not 'f1'"):
        f1.restore(snap.controllers["f2"], snap.clocks.__getitem__, 60)
    with pytest.raises(SnapshotError, match="not at hand"):
        f1.restore(snap.controllers["f1"], {}.__getitem__, 60)
    # its link holds clocks before the snapshot's tick only (a later one would be acted on
    # as the newest until then)
    state = msgpack.unpackb(msgpack.packb(snap.controllers["f1"]))
    state["inbox"]["latest"][0] = 60
    with pytest.raises(SnapshotError) as err:
        f1.restore(state, snap.clocks.__getitem__, 60)
    assert err.value.field == "state.inbox.latest[0]"


def test_a_snapshot_is_cut_into_parts_that_join_again():
    state = {"version": 1, "blob": "x" * 40_000, "inf": -math.inf}
    parts = [decode_state_part(p, "world") for p in state_msgs(5, 0.25, state)]
    assert [p.part for p in parts] == [0, 1, 2] and {p.parts for p in parts} == {3}
    assert all(len(p.data) <= 16 * 1024 for p in parts)
    assert dict(join_state(parts).state) == state
    with pytest.raises(Rejected, match="2 of 3 parts came"):
        join_state(parts[:2])
    with pytest.raises(Rejected, match="part 2 of tick 5 where part 1"):
        join_state([parts[0], parts[2], parts[1]])


def test_nan_in_a_snapshot_is_refused():
    parts = [decode_state_part(p, "f1") for p in state_msgs(0, 0.0, {"x": float("nan")})]
    with pytest.raises(Rejected, match="state/f1: x: NaN"):
        join_state(parts)


def test_a_large_swarm_logged_per_tick_forks_alike():
    """128 followers: world's contact check keeps its Verlet lists (more than
    GRID_FROM_ROBOTS robots), which a restore makes again, world's snapshot takes
    several parts, and the log is per tick: the fork is still the run."""
    cfg = with_overrides(load_config(CONFIGS / "swarm128.toml"),
                         {"sim.max_time_s": 3.0, "log.snapshot_every_s": 1.0})
    sc = to_scenario(cfg)
    messages: list[tuple[str, bytes]] = []
    run_in_process(sc, 0, keep_trajectory=False,
                   sink=lambda k, _t, d: messages.append((k, d)))
    assert len([1 for k, d in messages if k == "state/world"
                if decode_state_part(d, "world").tick == 20]) > 1
    forked: list[tuple[str, bytes]] = []
    fork_in_process(sc, 0, snapshot_at(messages, 20),
                    sink=lambda k, _t, d: forked.append((k, d)))
    assert from_tick(forked, 20) == from_tick(messages, 20)
