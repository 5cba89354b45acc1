"""The vectorised step is the per-robot step bit for bit (issue 34, item 1).

The in-process run steps every apf follower in one numpy computation a tick, and
world integrates, measures and checks every robot at once; a distributed run's
followers each step alone. These hold the two equal: the kernel against the
per-robot law on random swarms (near walls, with guidance and the swirl's state),
whole runs stepped both ways (1, 4, 33 and 128 followers, faults and noise on),
world's step, the paper's errors and the quick tests the kernel relies on.
"""

from __future__ import annotations

import dataclasses
import math
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.config import load_config, parse_config, to_scenario
from swarm.model import batchstep
from swarm.model import vecmath as vm
from swarm.model.apf_batch import ordered_sums
from swarm.model.faults import FaultPlan
from swarm.model.formation import robot_errors
from swarm.model.kinematics import step_unicycle, step_unicycles
from swarm.model.laws.apf import ApfLaw
from swarm.model.laws.contract import ObservationBatch
from swarm.model.metrics import ArrayMetrics, Metrics
from swarm.model.noise import DiffDrive, NoiseSpec, observe
from swarm.model.obstacles import ObstacleIndex
from swarm.model.runtime import WorldInput, follower_driver
from swarm.model.world import World
from swarm.runner.inprocess import run_in_process
from swarm.runner.scenarios import grid_scenario
from tests.conftest import CONFIGS

coordinate = st.floats(-3.0, 14.0, allow_nan=False)
heading = st.floats(-math.pi, math.pi)
pose = st.tuples(coordinate, coordinate, heading)


def bits(values):
    """Floats as their bit patterns (so that -0.0 and 0.0 differ, as in a stream)."""
    return np.asarray(values, dtype=np.float64).view(np.int64).tolist()


# -- the apf kernel against the per-robot law ---------------------------------------------
@settings(max_examples=120, deadline=None)
@given(st.lists(pose, min_size=2, max_size=14), st.sampled_from(["exp3", "exp6", "exp7"]),
       st.floats(0.0, 0.2), st.integers(0, 2**16))
def test_the_apf_batch_is_each_robot_alone(poses_drawn, exp, noise_m, seed):
    """Rows of one shared pose set and rows of their own (noisy) poses, several ticks
    (the swirl sign is state): every row's command is the law's alone, bit for bit."""
    sc = to_scenario(load_config(CONFIGS / f"{exp}.toml"))
    ids = ["leader", *(f.id for f in sc.followers)]
    poses = {ids[k] if k < len(ids) else f"r{k}": p for k, p in enumerate(poses_drawn)}
    robots = [r for r in ids[1:] if r in poses]
    alone = {r: follower_driver(sc, r) for r in robots}
    batched = {r: follower_driver(sc, r) for r in robots}
    spec = NoiseSpec(pose_sigma_m=noise_m)
    for tick in range(4):
        seen = {r: (poses if k % 2 or not noise_m else observe(poses, r, tick, seed, spec))
                for k, r in enumerate(robots)}
        obs = [batched[r].observe(tick, tick * sc.dt_s, tick, seen[r]) for r in robots]
        laws = [batched[r].law for r in robots]
        v, w = ApfLaw.command_batch(laws, ObservationBatch.of(obs))
        want = [alone[r](tick, tick * sc.dt_s, tick, seen[r]) for r in robots]
        assert bits(v) == bits([c[0] for c in want]) and bits(w) == bits([c[1] for c in want])
        assert [law.swirl_sign for law in laws] == [alone[r].law.swirl_sign for r in robots]
        poses = {r: (p[0] + 0.05 * math.cos(p[2]), p[1] + 0.05 * math.sin(p[2]), p[2])
                 for r, p in poses.items()}


#: Limits no command reaches: v = ‖F‖ and ω = e_θ, so that no last bit is clamped away.
UNSATURATED = {"v_max": 1e3, "omega_max": 1e3, "heading_gain": 1.0,
               "speed_alignment": "none"}


@pytest.mark.parametrize("apf", [{}, UNSATURATED], ids=["defaults", "unsaturated"])
def test_a_large_swarm_in_one_batch_is_each_robot_alone(apf):
    """2,000 followers crowded round a pillar (≈ 6 within ε0 each), in one batch: each
    row is the per-robot law's command (every term that is not exactly rounded is met
    thousands of times: a hypot or cube off by one ulp shows), and a row computed
    among 2,000 is the row computed alone (numpy's SIMD paths against its scalar tail)."""
    sc = to_scenario(parse_config({**grid_scenario(2000, seed=3), "apf": apf}))
    rng = random.Random(2)
    px, py = sc.map.obstacles[0]
    poses = {"leader": sc.leader_start}
    for f in sc.followers:  # 3 a square metre round the first pillar: ≈ 6 within ε0 each
        poses[f.id] = (px + rng.uniform(-13.0, 13.0), py + rng.uniform(-13.0, 13.0),
                       rng.uniform(-math.pi, math.pi))
    drivers = [follower_driver(sc, f.id) for f in sc.followers]
    alone = [follower_driver(sc, f.id) for f in sc.followers]
    for tick in range(2):
        obs = [d.observe(tick, 0.0, tick, poses) for d in drivers]
        batch = ObservationBatch.of(obs)
        v, w = ApfLaw.command_batch([d.law for d in drivers], batch)
        want = [d(tick, 0.0, tick, poses) for d in alone]
        assert bits(v) == bits([c[0] for c in want]) and bits(w) == bits([c[1] for c in want])
    assert sum(d.law.swirl_sign is not None for d in drivers) > 10  # near the pillar
    for k in rng.sample(range(len(obs)), 20):
        law = follower_driver(sc, obs[k].robot_id).law
        law.swirl_sign = drivers[k].law.swirl_sign
        v1, w1 = ApfLaw.command_batch([law], batch.take([k]))
        assert bits([v[k], w[k]]) == bits([v1[0], w1[0]])


# -- whole runs, batch against robot by robot --------------------------------------------
FAULTS = {"latency_s": 0.1, "jitter_s": 0.04, "dropout": 0.15}
NOISE = {"pose_sigma_m": 0.02, "heading_sigma_rad": 0.01, "v_sigma_mps": 0.01,
         "omega_sigma_radps": 0.01}
#: the command links faulty only: the followers see world's poses at once (the rows
#: taken from the tick's pose array), world holds what arrives
COMMANDS_FAULTY = {"links": {"followers->world": {"latency_s": 0.05, "dropout": 0.1}}}


def grid_run(n: int, sim_s: float, batch: bool, **sections):
    doc = grid_scenario(n, seed=n)
    doc.update(sections)
    sc = dataclasses.replace(to_scenario(parse_config(doc)), max_time_s=sim_s)
    return run_in_process(sc, 7, keep_trajectory=True, batch=batch)


@pytest.mark.parametrize(("n", "sim_s", "sections"), [
    (1, 6.0, {"faults": FAULTS, "noise": NOISE}),
    (4, 6.0, {"faults": FAULTS, "noise": NOISE}),
    (33, 4.0, {"faults": FAULTS, "noise": NOISE}),
    (128, 1.5, {"faults": FAULTS, "noise": NOISE}),
    (33, 6.0, {}),
    (128, 4.0, {"faults": COMMANDS_FAULTY, "noise": {"v_sigma_mps": 0.02}}),
    (33, 3.0, {"noise": {"pose_sigma_m": 0.02}}),
], ids=["1-faults-noise", "4-faults-noise", "33-faults-noise", "128-faults-noise",
        "33-clean", "128-command-faults", "33-sensing-noise"])
def test_a_run_stepped_in_batches_is_the_run_stepped_robot_by_robot(n, sim_s, sections,
                                                                    monkeypatch):
    monkeypatch.setattr(batchstep, "BATCH_FROM_FOLLOWERS", 1)  # a batch of any size
    one, many = grid_run(n, sim_s, False, **sections), grid_run(n, sim_s, True, **sections)
    assert one.ticks == many.ticks > 10
    a, b = one.trajectory.as_array(), many.trajectory.as_array()
    assert a.shape == b.shape and bits(a.ravel()) == bits(b.ravel())
    ca, cb = one.trajectory.recorder.commands(), many.trajectory.recorder.commands()
    assert bits(ca.ravel()) == bits(cb.ravel())
    assert one.done == many.done
    assert np.nanmax(np.abs(ca)) > 0  # the robots moved


# -- world --------------------------------------------------------------------------------
command = st.one_of(st.floats(-2.0, 2.0, allow_nan=False), st.just(0.0), st.just(-0.0),
                    st.floats(-1e-8, 1e-8), st.just(math.nan))


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(pose, command, command), min_size=41, max_size=90),
       st.booleans(), st.booleans())
def test_worlds_step_of_everyone_at_once_is_its_loop(rows, noisy, drive):
    def world():
        poses = {("leader" if k == 0 else f"f{k}"): p for k, (p, _, _) in enumerate(rows)}
        return World(0.05, 0.15, ObstacleIndex([]), (0.0, 0.0, 0.0), 0.1, 0.1, 0.01, None,
                     poses, {}, tick=3, seed=5,
                     noise=NoiseSpec(v_sigma_mps=0.05, omega_sigma_radps=0.05) if noisy
                     else None, drive=DiffDrive(0.3, 0.5) if drive else None,
                     leader_limits=(1.0, 1.5), follower_limits=(0.6, 2.0))

    commands = {("leader" if k == 0 else f"f{k}"): (v, w) for k, (_, v, w) in enumerate(rows)}
    commands["nobody"] = (1.0, 1.0)  # a command of no robot of the world: ignored
    vector, loop = world(), world()
    applied = vector.step(commands)  # above VECTOR_FROM_ROBOTS: every robot at once
    want = {}
    for rid, (v, w) in commands.items():  # robot by robot: the loop
        want.update(loop.step({rid: (v, w)}))
        loop.tick -= 1
    assert vector.tick == loop.tick + 1 == 4
    assert list(applied) == list(want)
    assert bits([x for c in applied.values() for x in c]) == \
        bits([x for c in want.values() for x in c])
    assert bits([x for p in vector.poses.values() for x in p]) == \
        bits([x for p in loop.poses.values() for x in p])


@settings(max_examples=150, deadline=None)
@given(pose, st.floats(-2.0, 2.0), st.one_of(st.floats(-3.0, 3.0), st.floats(-1e-8, 1e-8)))
def test_the_arc_of_many_is_the_arc_of_one(p, v, w):
    x, y, th = step_unicycles(*(np.array([c] * 3) for c in p), np.array([v] * 3),
                              np.array([w] * 3), 0.05)
    assert bits([x[1], y[1], th[1]]) == bits(step_unicycle(p, v, w, 0.05))


@settings(max_examples=60, deadline=None)
@given(st.lists(pose, min_size=42, max_size=80), st.integers(0, 3))
def test_the_papers_errors_of_many_followers_are_each_ones(poses_drawn, chain_every):
    poses = {("leader" if k == 0 else f"f{k}"): p for k, p in enumerate(poses_drawn)}
    slots = {r: (1.0 + 0.1 * k, 0.3 * k - 2.0) for k, r in enumerate(poses) if r != "leader"}
    refs = {r: ("f1" if chain_every and k % (chain_every + 1) == 0 and r != "f1" else "leader")
            for k, r in enumerate(slots)}
    refs["f9"] = "ghost"  # a reference not in the world: no error
    got = robot_errors((5.0, 5.0, 0.0), poses, slots, refs)
    one_by_one = {}
    for r in poses:  # below the vector size: the loop
        small = {"leader": poses["leader"], **({r: poses[r]} if r != "leader" else {}),
                 **({refs[r]: poses[refs[r]]} if refs.get(r) in poses else {})}
        one_by_one.update(robot_errors((5.0, 5.0, 0.0), small, slots, refs))
    assert list(got) == [r for r in poses if r in one_by_one] and "f9" not in got
    assert all(bits(got[r]) == bits(one_by_one[r]) for r in one_by_one)


# -- what the kernel relies on -------------------------------------------------------------
@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 6), st.floats(-1e3, 1e3)), max_size=40))
def test_ordered_sums_add_as_the_loop_adds(pairs):
    pairs.sort(key=lambda p: p[0])  # grouped by row, in their order within it
    rows = np.array([r for r, _ in pairs], dtype=np.int64)
    terms = np.array([t for _, t in pairs], dtype=np.float64)
    want = [0.0] * 7
    for r, t in pairs:
        want[r] += t
    assert bits(ordered_sums(rows, terms, 7)) == bits(want)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)), min_size=1),
       st.integers(0, 2**32))
def test_vecmath_is_math_element_by_element(pairs, seed):
    """Drawn values, and 5,000 random ones (a last-bit difference is rare: numpy's hypot
    differs from math.hypot in about 0.6 % of pairs)."""
    rng = np.random.default_rng(seed)
    a, b = (np.concatenate((np.array(c, dtype=np.float64), rng.uniform(-20.0, 20.0, 5000)))
            for c in zip(*pairs, strict=True))
    assert bits(vm.hypot(a, b)) == bits(list(map(math.hypot, a.tolist(), b.tolist())))
    assert bits(vm.atan2(a, b)) == bits(list(map(math.atan2, a.tolist(), b.tolist())))
    assert bits(vm.sin(a)) == bits(list(map(math.sin, a.tolist())))
    assert bits(vm.cos(a)) == bits(list(map(math.cos, a.tolist())))
    assert bits(vm.cube(np.abs(a))) == bits([abs(x) ** 3 for x in a.tolist()])
    wrap = [(x + math.pi) % (2.0 * math.pi) - math.pi for x in a.tolist()]
    assert bits(vm.wrap_angle(a)) == bits(wrap)
    assert bits(vm.saturate(a, 2.0)) == bits([math.copysign(min(abs(x), 2.0), x)
                                              for x in a.tolist()])


cells = st.lists(st.tuples(st.integers(0, 8), st.integers(0, 8)), max_size=6)


@settings(max_examples=150, deadline=None)
@given(cells, st.lists(st.tuples(coordinate, coordinate, coordinate, coordinate),
                       min_size=1, max_size=20), st.floats(0.05, 1.5))
def test_the_quick_tests_never_skip_what_the_full_ones_find(occupied, segments, radius):
    index = ObstacleIndex([(i + 0.5, j + 0.5) for i, j in occupied])
    ax, ay, bx, by = (np.array(c, dtype=np.float64) for c in zip(*segments, strict=True))
    clear = index.segments_surely_clear(ax, ay, bx, by, radius)
    near = index.maybe_near(ax, ay, radius)
    for k, (a_x, a_y, b_x, b_y) in enumerate(segments):
        if clear[k]:
            assert index.segment_clear((a_x, a_y), (b_x, b_y), radius)
        if not near[k]:
            assert index.near(a_x, a_y, radius) == []


# -- world's input and the metrics ---------------------------------------------------------
ROBOTS = ["f1", "f2", "f3", "f4"]
#: per robot: from which tick it is silent and for how long, and a tick it is parked
silences = st.lists(st.tuples(st.integers(0, 40), st.integers(0, 30), st.integers(-1, 60)),
                    min_size=4, max_size=4)


@settings(max_examples=80, deadline=None)
@given(silences)
def test_a_perfect_links_shortcut_holds_what_its_link_and_hold_give(script):
    """World's input of perfect command links, taken in without the link's calls, against
    the same links through them: the same commands, notes and stale events, tick after
    tick, as robots fall silent (stale after 0.5 s: 10 ticks), come back and are parked."""
    quick = WorldInput(FaultPlan(staleness_s=0.5), ROBOTS, 0)
    slow = WorldInput(FaultPlan(staleness_s=0.5), ROBOTS, 0, at_once=False)
    events = []
    for k in range(70):
        received = {r: (0.1 * k, -0.01 * k)
                    for r, (start, length, _) in zip(ROBOTS, script, strict=True)
                    if not start <= k < start + length}
        parked = frozenset(r for r, (_, _, at) in zip(ROBOTS, script, strict=True) if at == k)
        got = quick.apply(k, k * 0.05, received, parked)
        assert got == slow.apply(k, k * 0.05, received, parked)
        events += got[2]
    if any(length > 11 for _, length, _ in script):
        assert any(e["stale"] for e in events) and any(not e["stale"] for e in events)

@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32), st.integers(1, 40), st.integers(1, 40))
def test_the_vectorised_metrics_are_the_loops(seed, robots, ticks):
    """ArrayMetrics (a large swarm's) against Metrics (the loop), robots joining one a
    tick, the summaries compared every tick: a sum's first terms show a last bit that a
    longer sum may hide."""
    rng = random.Random(seed)
    ids = [f"r{k}" for k in range(robots)]
    new, old = ArrayMetrics(0.05, 0.05, 0.05), Metrics(0.05, 0.05, 0.05)
    poses = {r: (rng.uniform(-5, 5), rng.uniform(-5, 5), 0.0) for r in ids}
    for tick in range(ticks):
        here = [r for k, r in enumerate(ids) if k <= tick]  # one more joins every tick
        errors = {r: (abs(rng.gauss(0, 0.08)), abs(rng.gauss(0, 0.08))) for r in here}
        poses = {r: (p[0] + rng.uniform(-0.1, 0.1), p[1] + rng.uniform(-0.1, 0.1), 0.0)
                 for r, p in poses.items()}
        new.errors(tick, poses, errors)
        old.errors(tick, poses, errors)
        commands = {r: (rng.uniform(-1, 1), rng.uniform(-2, 2)) for r in ids}
        new.applied(commands)
        old.applied(commands)
        got, want = new.summary(tick), old.summary(tick)
        assert got["time_to_formation_s"] == want["time_to_formation_s"]
        assert list(got["robots"]) == list(want["robots"])
        for robot, figures in want["robots"].items():
            assert list(got["robots"][robot]) == list(figures)
            assert [None if v is None else bits([v]) for v in got["robots"][robot].values()] \
                == [None if v is None else bits([v]) for v in figures.values()]
