"""World's contact list equals looking at all pairs, tick after tick (property tests)."""

from __future__ import annotations

import math
import random

from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.model.collision import obstacle_gaps, robot_contacts_all_pairs
from swarm.model.contact_list import SKIN_M, ClearanceList, ContactList
from swarm.model.neighbours import GRID_FROM_ROBOTS
from swarm.model.obstacles import ObstacleIndex


def lattice_or_scatter(rng, n, lattice):
    """``n`` robots on a 1.2 m lattice (hundreds of pairs tied at the minimum, as a
    column in its slots) or scattered over a square that crowds them."""
    if lattice:
        return [(1.2 * (i % 8), 1.2 * (i // 8)) for i in range(n)]
    side = math.sqrt(n) * 0.9
    return [(rng.uniform(0, side), rng.uniform(0, side)) for _ in range(n)]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32), st.integers(GRID_FROM_ROBOTS - 3, 90),
       st.booleans(), st.sampled_from([0.0, 0.01, 0.05, 0.2, 0.6, 3.0]),
       st.sampled_from([0.0, 0.05, 0.4, 2.0]), st.floats(0.05, 1.0), st.integers(5, 40))
def test_every_tick_equals_all_pairs_as_the_robots_move_and_join(seed, n, lattice, step,
                                                                drift, radius, ticks):
    """What world keeps (the contacts, and the running minimum separation) is all pairs'
    bit for bit, whatever the robots do: stand still, creep, or move farther than
    the skin in one tick, all drifting together or not, with robots joining (from
    below the size where the list is used to above it)."""
    rng = random.Random(seed)
    pts = lattice_or_scatter(rng, n, lattice)
    poses = {f"r{i}": (x, y, 0.0) for i, (x, y) in enumerate(pts)}
    contacts, running = ContactList(), math.inf
    for tick in range(ticks):
        got = contacts.contacts(poses, radius, running)
        want = robot_contacts_all_pairs(poses, radius)
        assert sorted(got[0]) == sorted(want[0]), f"tick {tick}"
        assert min(running, got[1]) == min(running, want[1]), f"tick {tick}"
        running = min(running, want[1])
        moved = {}
        cx, cy = rng.uniform(-drift, drift), rng.uniform(-drift, drift)  # everyone's
        for r, (x, y, th) in poses.items():
            if rng.random() < 0.5:  # some stand still; one far mover is enough
                moved[r] = (x + cx + rng.uniform(-step, step),
                            y + cy + rng.uniform(-step, step), th)
            else:
                moved[r] = (x + cx, y + cy, th)
        if rng.random() < 0.1:
            x, y, _ = rng.choice(list(moved.values()))
            moved[f"j{tick}"] = (x + radius, y, 0.0)  # a join, on top of someone
        poses = moved


def test_the_list_is_kept_while_the_robots_creep_and_made_again_once_they_move():
    """Not rebuilt every tick (else it saves nothing), and rebuilt once two robots may
    have closed in by the skin: a test of the list, not of the search behind it."""
    poses = {f"r{i}": (1.2 * (i % 8), 1.2 * (i // 8), 0.0) for i in range(64)}
    contacts, running = ContactList(), math.inf
    for k in range(20):  # r0 creeps 5 mm a tick: 0.1 m, within half the skin
        moved = {r: (x + (0.005 * k if r == "r0" else 0.0), y, th)
                 for r, (x, y, th) in poses.items()}
        running = min(running, contacts.contacts(moved, 0.15, running)[1])
    assert contacts.rebuilds == 1
    moved = {r: (x + (SKIN_M / 2 + 0.01 if r == "r0" else 0.0), y, th)
             for r, (x, y, th) in poses.items()}
    contacts.contacts(moved, 0.15, running)
    assert contacts.rebuilds == 2


def test_a_formation_moving_as_one_keeps_its_list():
    """Its gaps do not change however far it goes: the moves are taken less their mean."""
    poses = {f"r{i}": (1.2 * (i % 8), 1.2 * (i // 8), 0.0) for i in range(64)}
    contacts, running = ContactList(), math.inf
    for k in range(40):  # 40 ticks of 0.05 m, 2 m in all: eight skins
        shifted = {r: (x + 0.05 * k, y - 0.02 * k, th) for r, (x, y, th) in poses.items()}
        got = contacts.contacts(shifted, 0.15, running)
        assert min(running, got[1]) == min(running, robot_contacts_all_pairs(shifted, 0.15)[1])
        running = min(running, got[1])
    assert contacts.rebuilds == 1


def test_below_the_grids_size_or_before_a_bound_the_plain_search_answers():
    few = {f"r{i}": (float(i), 0.0, 0.0) for i in range(GRID_FROM_ROBOTS)}
    many = {f"r{i}": (float(i), 0.0, 0.0) for i in range(GRID_FROM_ROBOTS + 1)}
    contacts = ContactList()
    assert contacts.contacts(few, 0.6, 1.0) == robot_contacts_all_pairs(few, 0.6)
    assert contacts.contacts(many, 0.6, math.inf)[0] == robot_contacts_all_pairs(many, 0.6)[0]
    assert contacts.rebuilds == 0


def test_a_wider_bound_than_the_list_was_made_for_makes_it_again():
    """World's bound only falls; a caller whose bound grows still gets the minimum."""
    poses = {f"r{i}": (3.0 * i, 0.0, 0.0) for i in range(GRID_FROM_ROBOTS + 1)}
    contacts = ContactList()
    assert contacts.contacts(poses, 0.15, 1.0)[1] >= 1.0  # nobody within 1 m
    assert contacts.contacts(poses, 0.15, 5.0)[1] == 3.0


def gaps_of_every_robot(poses, index, radius, below):
    """The reference: every robot measured against the cells, every tick."""
    limit = max(below, 0.0) + radius
    if not len(index):
        return {}
    return {r: d - radius for r, p in poses.items()
            if (d := index.distance_below(p[0], p[1], limit)) < limit}


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**32), st.integers(1, 70),
       st.lists(st.tuples(st.integers(-6, 6), st.integers(-6, 6)), max_size=12),
       st.sampled_from([0.0, 0.01, 0.05, 0.3, 2.0]), st.floats(0.05, 0.5),
       st.integers(5, 40))
def test_the_clearances_kept_are_every_robots_measured_tick_after_tick(seed, n, occupied,
                                                                     step, radius, ticks):
    """The gaps world gets (contacts, and every gap below the running minimum) are those
    of measuring every robot each tick, exactly, as robots move, stand and join; and
    those of the search world made before (numpy's pick above 40 robots)."""
    rng = random.Random(seed)
    index = ObstacleIndex([(i + 0.5, j + 0.5) for i, j in occupied])
    poses = {f"r{i}": (rng.uniform(-8, 8), rng.uniform(-8, 8), 0.0) for i in range(n)}
    clearances, running = ClearanceList(), math.inf
    for tick in range(ticks):
        want = gaps_of_every_robot(poses, index, radius, running)
        assert clearances.gaps(poses, index, radius, running) == want, f"tick {tick}"
        assert obstacle_gaps(poses, index, radius, running) == want, f"tick {tick}"
        running = min([running, *want.values()])
        poses = {r: (x + rng.uniform(-step, step), y + rng.uniform(-step, step), th)
                 if rng.random() < 0.5 else (x, y, th) for r, (x, y, th) in poses.items()}
        if rng.random() < 0.1:
            poses[f"j{tick}"] = (rng.uniform(-8, 8), rng.uniform(-8, 8), 0.0)


def test_a_robot_far_from_every_cell_is_not_measured_again_until_it_may_be_near():
    index = ObstacleIndex([(10.5, 0.5)])
    clearances = ClearanceList()
    poses = {"a": (0.0, 0.0, 0.0), "b": (9.0, 0.0, 0.0)}
    assert clearances.gaps(poses, index, 0.2, 2.0) == {"b": 1.0 - 0.2}
    for k in range(1, 6):  # a creeps 0.1 m a tick: still 9.5 m from the cell
        assert clearances.gaps({"a": (0.1 * k, 0.0, 0.0), "b": (9.0, 0.0, 0.0)}, index,
                               0.2, 0.9) == {"b": 1.0 - 0.2}
    assert clearances.measured == 2 + 5  # b each tick (it is near), a once
    assert clearances.gaps({"a": (9.5, 0.0, 0.0), "b": (9.0, 0.0, 0.0)}, index, 0.2,
                           0.9) == {"a": 0.5 - 0.2, "b": 1.0 - 0.2}
    assert clearances.measured == 2 + 5 + 2  # a jumped near the cell: measured again
