"""Neighbour search equals looking at all pairs, exactly (property tests on random swarms)."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

import swarm.model.neighbours as nb
from swarm.model.apf import ApfParams, apf_force
from swarm.model.collision import CONTACT_CELL_M, robot_contacts_all_pairs
from swarm.model.neighbours import NeighbourGrid, grid_of, pairs_within
from swarm.model.obstacles import ObstacleIndex

coord = st.floats(-15, 15, allow_nan=False)
swarms = st.lists(st.tuples(coord, coord, st.floats(-3.1, 3.1)), min_size=1, max_size=80)
PARAMS = ApfParams(0.5, 0.05, 0.6, 0.8, 0.6, 2.0, 2.0, 0.01)


def as_poses(points):
    return {f"r{i}": p for i, p in enumerate(points)}


def cell_neighbours(pts, cell_m):
    """The reference: for each point a, the points b > a in the 3 × 3 cells of side
    ``cell_m`` round it (every pair closer than ``cell_m`` is among them)."""
    cells = {}
    for i, (x, y) in enumerate(pts):
        cells.setdefault((math.floor(x / cell_m), math.floor(y / cell_m)), []).append(i)
    out = []
    for (cx, cy), members in cells.items():
        block = [b for i in range(cx - 1, cx + 2) for j in range(cy - 1, cy + 2)
                 for b in cells.get((i, j), ())]
        out += [(a, [b for b in block if b > a]) for a in members]
    return out


@settings(max_examples=200, deadline=None)
@given(swarms, st.floats(0.05, 1.0))
def test_contacts_and_min_separation_equal_all_pairs(points, radius):
    poses = as_poses(points)
    grid = pairs_within(poses, 2 * radius, max(2 * radius, CONTACT_CELL_M))
    plain = robot_contacts_all_pairs(poses, radius)
    assert sorted(grid[0]) == sorted(plain[0])
    assert grid[1] == plain[1]



@settings(max_examples=200, deadline=None)
@given(swarms, st.floats(0.05, 1.0), st.floats(0.0, 40.0))
def test_a_running_minimum_below_which_to_look_keeps_the_minimum_exact(points, radius, below):
    """World keeps min(running, this tick's): with the running minimum as the bound,
    that min and the contacts equal all pairs' whatever the spacing."""
    poses = as_poses(points)
    grid = pairs_within(poses, 2 * radius, max(2 * radius, CONTACT_CELL_M), below)
    plain = robot_contacts_all_pairs(poses, radius)
    assert sorted(grid[0]) == sorted(plain[0])
    assert min(below, grid[1]) == min(below, plain[1])
    assert grid[1] == plain[1] or grid[1] >= below


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([-2.0, -1.0, -0.5, 0.0, 0.3, 1.0, 2.5]), st.floats(
    -3, 3)), min_size=2, max_size=40), st.sampled_from([0.5, 1.0, 1.7]))
def test_the_vectorised_pairs_are_the_cell_loops_pairs(points, cell):
    """Points on cell edges too: the pairs found by numpy are the loop's, each once."""
    a, b, dist = nb.adjacent_pairs(points, cell)
    loop = sorted((i, j) for i, near in cell_neighbours(points, cell) for j in near)
    assert list(zip(a.tolist(), b.tolist(), strict=True)) == loop
    assert all(abs(d - math.dist(points[i], points[j])) <= 1e-12 * (1 + d)
               for i, j, d in zip(a.tolist(), b.tolist(), dist.tolist(), strict=True))


def test_a_sparse_large_swarm_is_not_searched_by_all_pairs():
    """1,000 robots 1.5 m apart: the second look uses the running minimum as its cell."""
    import random

    rng = random.Random(5)
    pts = [(1.5 * (i % 40) + rng.uniform(0, 0.01), 1.5 * (i // 40), 0.0) for i in range(1000)]
    poses = as_poses(pts)
    want = robot_contacts_all_pairs(poses, 0.15)[1]
    calls = []

    real = nb.adjacent_pairs
    nb.adjacent_pairs = lambda p, c: calls.append(c) or real(p, c)
    try:
        got = pairs_within(poses, 0.3, CONTACT_CELL_M, below_m=1.6)
    finally:
        nb.adjacent_pairs = real
    assert got[1] == want and calls[0] == CONTACT_CELL_M
    assert len(calls) == 2 and CONTACT_CELL_M < calls[1] <= 1.6  # the second look


@settings(max_examples=200, deadline=None)
@given(swarms, st.integers(0, 79))
def test_repulsion_from_neighbours_equals_repulsion_from_all(points, k):
    poses = as_poses(points)
    me_id = f"r{k % len(points)}"
    me = poses[me_id]
    everyone = [p for r, p in poses.items() if r != me_id]
    near = NeighbourGrid(poses, PARAMS.eps0_robot).others_near(me_id, me[0], me[1])
    slot = (me[0] + 1.0, me[1] - 0.5)
    empty = ObstacleIndex([])
    assert apf_force(me, slot, empty, near, PARAMS) == apf_force(me, slot, empty, everyone,
                                                                  PARAMS)
    within = [p for p in everyone if math.hypot(p[0] - me[0], p[1] - me[1]) <= 0.8]
    assert all(p in near for p in within)


@settings(max_examples=200, deadline=None)
@given(swarms, st.integers(0, 79))
def test_the_first_query_scans_a_later_one_shares_the_grid_and_both_repel_alike(points, k):
    """One query on a poses object (a controller process) scans them; a second on the
    same object (the in-process run) builds the grid: the forces are equal bit for bit."""
    poses = as_poses(points)
    me_id = f"r{k % len(points)}"
    me = poses[me_id]
    everyone = [p for r, p in poses.items() if r != me_id]
    scanned = nb.others_near(poses, me_id, me[0], me[1], PARAMS.eps0_robot)
    assert nb._last is None or nb._last[0] is not poses  # no grid for one query
    shared = nb.others_near(poses, me_id, me[0], me[1], PARAMS.eps0_robot)
    assert nb._last is not None and nb._last[0] is poses  # the second built it
    slot = (me[0] + 1.0, me[1] - 0.5)
    empty = ObstacleIndex([])
    want = apf_force(me, slot, empty, everyone, PARAMS)
    assert apf_force(me, slot, empty, scanned, PARAMS) == want
    assert apf_force(me, slot, empty, shared, PARAMS) == want
    within = [p for p in everyone if math.hypot(p[0] - me[0], p[1] - me[1]) <= 0.8]
    assert all(p in scanned for p in within)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([-1.6, -0.8, 0.0, 0.8, 0.8 + 1e-16, 1.6, 2.4]) |
                          coord, st.sampled_from([0.0, 0.8, -0.8, 1.6]) | coord,
                          st.just(0.0)), min_size=1, max_size=60),
       st.sampled_from([0.8, 0.5, 1.0]))
def test_the_grid_finds_for_each_robot_what_the_scan_does(points, radius):
    """Every robot's list, in order, with robots on cell edges and exactly ``radius``
    apart; a point that is no robot's position is scanned."""
    poses = as_poses(points)
    grid = NeighbourGrid(poses, radius)

    def scan(robot, x, y):
        return [p for r, p in poses.items()
                if -radius <= p[0] - x <= radius and -radius <= p[1] - y <= radius
                and r != robot]
    for robot, p in poses.items():
        assert grid.others_near(robot, p[0], p[1]) == scan(robot, p[0], p[1])
    assert grid.others_near("r0", 0.3, -0.2) == scan("r0", 0.3, -0.2)


def test_the_grid_is_shared_by_everyone_handed_the_same_poses():
    poses = as_poses([(0.0, 0.0, 0.0), (0.5, 0.0, 0.0)])
    assert grid_of(poses, 0.8) is grid_of(poses, 0.8)
    assert grid_of(dict(poses), 0.8) is not grid_of(poses, 0.8)


def test_a_large_swarm_goes_through_the_grid_and_agrees():
    import random

    from swarm.model.collision import robot_contacts
    from swarm.model.neighbours import GRID_FROM_ROBOTS

    rng = random.Random(3)
    poses = as_poses([(rng.uniform(0, 20), rng.uniform(0, 20), 0.0)
                      for _ in range(GRID_FROM_ROBOTS * 3)])
    got, want = robot_contacts(poses, 0.15), robot_contacts_all_pairs(poses, 0.15)
    assert sorted(got[0]) == sorted(want[0]) and got[1] == want[1]


cells = st.lists(st.tuples(st.integers(-12, 12), st.integers(-12, 12)), max_size=30)


@settings(max_examples=200, deadline=None)
@given(swarms, cells, st.floats(0.05, 1.0), st.floats(-1.0, 10.0))
def test_obstacle_gaps_below_a_running_minimum_are_the_full_gaps(points, occupied, radius,
                                                                  below):
    """Every gap a contact or a new minimum needs is there, with the full search's value."""
    from swarm.model.collision import obstacle_gaps

    poses = as_poses(points)
    index = ObstacleIndex([(i + 0.5, j + 0.5) for i, j in occupied])
    full = obstacle_gaps(poses, index, radius)
    bounded = obstacle_gaps(poses, index, radius, below)
    needed = {r: g for r, g in full.items() if g < max(below, 0.0)}
    assert {r: bounded[r] for r in needed if r in bounded} == needed
    assert all(bounded[r] == full[r] for r in bounded)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(coord, coord, st.just(0.0)), min_size=41, max_size=90), cells,
       st.floats(0.05, 1.0), st.one_of(st.floats(-1.0, 10.0), st.just(math.inf)))
def test_a_large_swarms_obstacle_gaps_are_the_per_robot_loops(points, occupied, radius,
                                                               below):
    """Over 40 robots numpy picks whom to measure: the gaps are the loop's, exactly."""
    from swarm.model.collision import obstacle_gaps

    poses = as_poses(points)
    index = ObstacleIndex([(i + 0.5, j + 0.5) for i, j in occupied])
    limit = max(below, 0.0) + radius
    loop = {r: d - radius for r, p in poses.items()
            if (d := index.distance_below(p[0], p[1], limit)) < limit} if occupied else {}
    assert obstacle_gaps(poses, index, radius, below) == loop


edgy = st.one_of(coord, st.sampled_from([0.0, 0.8, -0.8, 0.4, 1.6, 0.1 + 0.7]))
edgy_swarms = st.lists(st.tuples(edgy, edgy, st.floats(-3.1, 3.1)), min_size=1, max_size=80)


@settings(max_examples=300, deadline=None)
@given(edgy_swarms, st.integers(0, 79), st.sampled_from([0.8, 0.5, 1e-9]))
def test_a_decoded_clock_finds_the_neighbours_the_dict_does_bit_for_bit(points, k, radius):
    """A controller process reads its poses from the clock (a PoseTable); the in-process
    run hands the controllers a dict: the neighbours, their order and their bits agree,
    on the box's edge too (coordinates at ±ε0 from each other)."""
    import struct

    from swarm.bus.codec import clock_msg
    from swarm.bus.messages import decode_clock
    from swarm.model.posetable import PoseTable

    poses = as_poses(points)
    table = decode_clock(clock_msg(1, 0.05, poses)).poses
    assert isinstance(table, PoseTable) and table == poses and list(table) == list(poses)
    me_id = f"r{k % len(points)}"
    me = poses[me_id]
    assert table[me_id] == me and "nobody" not in table and me_id in table
    nb._scanned = None
    want = nb.others_near(poses, me_id, me[0], me[1], radius)  # the dict's scan
    got = nb.others_near(table, me_id, me[0], me[1], radius)

    def bits(ps):
        return [struct.pack("<3d", *p) for p in ps]

    assert bits(got) == bits(want)
    assert bits(nb.all_others(table, me_id)) == bits(nb.all_others(poses, me_id))
    slot = (me[0] + 1.0, me[1] - 0.5)
    empty = ObstacleIndex([])
    assert apf_force(me, slot, empty, got, PARAMS) == apf_force(me, slot, empty, want, PARAMS)


@settings(max_examples=300, deadline=None)
@given(edgy_swarms, st.integers(0, 79))
def test_a_controller_is_repelled_by_the_robots_within_eps0_of_a_clock_of_any_size(points, k):
    """A decoded clock of a few robots is not handed whole to the force's loop: its box
    test leaves out the far robots (none of which adds a term), and the force is
    everyone's, bit for bit; a dict of as few goes whole (a grid would cost more)."""
    from swarm.bus.codec import clock_msg
    from swarm.bus.messages import decode_clock

    poses = as_poses(points)
    table = decode_clock(clock_msg(1, 0.05, poses)).poses
    me_id = f"r{k % len(points)}"
    me = poses[me_id]
    everyone = [p for r, p in poses.items() if r != me_id]
    r = PARAMS.eps0_robot
    got = nb.repellers(table, me_id, me[0], me[1], r)
    box = [p for p in everyone if abs(p[0] - me[0]) <= r and abs(p[1] - me[1]) <= r]
    assert got == box  # the far ones left out, the near ones in order
    if len(poses) <= nb.GRID_FROM_ROBOTS:
        assert nb.repellers(poses, me_id, me[0], me[1], r) == everyone
    slot = (me[0] + 1.0, me[1] - 0.5)
    empty = ObstacleIndex([])
    assert apf_force(me, slot, empty, got, PARAMS) == apf_force(me, slot, empty, everyone,
                                                                 PARAMS)


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 60), st.data())
def test_a_follower_commands_the_same_from_a_clock_as_from_the_in_process_dict(n, data):
    """End to end: a follower process (its poses a decoded clock, repelled by the box's
    robots) and the in-process run (a dict: everyone up to 40 robots, the grid above)
    give the same command, bit for bit, tick after tick."""
    from swarm.bus.codec import clock_msg
    from swarm.bus.messages import decode_clock
    from swarm.config import parse_config, to_scenario
    from swarm.model.controllers import FollowerController
    from swarm.runner.scenarios import grid_scenario

    sc = to_scenario(parse_config(grid_scenario(n)))
    ids = ["leader", *sc.follower_ids]
    near = st.floats(-2.5, 2.5) | st.sampled_from([0.0, 0.8, -0.8, 1.6])
    pose = st.tuples(near, near, st.floats(-3.1, 3.1))
    poses = dict(zip(ids, data.draw(st.lists(pose, min_size=len(ids), max_size=len(ids))),
                     strict=True))
    robot = ids[data.draw(st.integers(1, len(ids) - 1))]
    in_process, process = (FollowerController.for_robot(sc, robot) for _ in range(2))
    for tick in range(3):  # a swirl sign, once chosen, is kept from tick to tick
        nb._scanned = None
        table = decode_clock(clock_msg(tick, 0.05 * tick, poses)).poses
        assert process.command(table) == in_process.command(poses)
        poses = {r: (x + 0.01, y - 0.02, th) for r, (x, y, th) in poses.items()}


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([-2.0, -1.0, -0.5, 0.0, 0.3, 1.0, 2.5]) | coord,
                          coord, st.just(0.0)), min_size=1, max_size=60),
       st.sampled_from([0.5, 0.8, 1.7, 6.0]), st.data())
def test_the_box_pairs_of_some_points_are_theirs_among_all(points, box, data):
    """A pool asks for the pairs of its own robots only: those are, in order, what the
    pairs of every point give for them."""
    import numpy as np
    xy = np.array(points, dtype=np.float64)
    of = sorted(data.draw(st.sets(st.integers(0, len(points) - 1), min_size=1)))
    me, other = nb.box_pairs(xy, box)
    mine = np.isin(me, of)
    some_me, some_other = nb.box_pairs(xy, box, np.array(of, dtype=np.int64))
    assert some_me.tolist() == me[mine].tolist()
    assert some_other.tolist() == other[mine].tolist()
