"""Beyond the paper's seven: random solvable scenarios must converge without collision.

"Solvable" is stated, not hidden: the formation's slots are at least 1 m apart
(the robot–robot ε0 is 0.8 m, so the formation is a force equilibrium), every
slot at the goal keeps 0.7 m from every obstacle cell, and the robots start
apart. A failing example is printed by hypothesis with its whole config.

Up to four followers, the paper's largest formation. With up to six, hypothesis
found a crossing the law does not resolve (two followers pressed together in the
gap between two obstacle cells, 0.27 m apart at 32 s): it is kept below as a known
limit (``test_a_crossing_in_a_gap_between_cells_still_collides``), and
``docs/results.md`` says so. Hypothesis draws some of its floats from constants
in the modules loaded (``hypothesis.internal.conjecture.providers``), so which
examples a run tries depends on what the session imported: the suite's run is the
reference, the same on every run of one commit.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from swarm.config import ConfigError, parse_config, to_scenario
from swarm.model.formation import formation_slot
from swarm.model.grid import point_to_cells_distance
from swarm.runner.inprocess import run_in_process
from swarm.runner.outputs import ACCURACY_M, ACCURACY_RAD, errors_of


@st.composite
def scenarios(draw):
    lx, ly = draw(st.floats(0.0, 2.0)), draw(st.floats(4.0, 8.0))
    lth = draw(st.floats(-math.pi / 2, math.pi / 2))
    gx, gy = draw(st.floats(10.0, 12.0)), draw(st.floats(3.0, 9.0))
    gth = draw(st.floats(-math.pi, math.pi))
    cells = draw(st.sets(st.tuples(st.sampled_from([5.5, 6.5]),
                                   st.sampled_from([3.5, 4.5, 5.5, 6.5, 7.5, 8.5])),
                         max_size=4))
    n = draw(st.integers(1, 4))
    formation = [(draw(st.floats(1.0, 3.0)), draw(st.floats(-1.2, 1.2))) for _ in range(n)]
    jitter = [(draw(st.floats(-0.5, 0.5)), draw(st.floats(-0.5, 0.5)),
               draw(st.floats(-math.pi, math.pi))) for _ in range(n)]
    return (lx, ly, lth), (gx, gy, gth), sorted(cells), formation, jitter


def check_solvable(leader, goal, cells, formation, jitter):
    obstacles = np.array(cells, dtype=float).reshape(-1, 2)
    slots_goal = [formation_slot(goal, d, p) for d, p in formation]
    slots_start = [formation_slot(leader, d, p) for d, p in formation]
    for a in range(len(formation)):
        for b in range(a + 1, len(formation)):
            assume(math.dist(slots_goal[a], slots_goal[b]) >= 1.0)
        if len(obstacles):
            assume(point_to_cells_distance(*slots_goal[a], obstacles).min() >= 0.7)
    starts = [(sx + jx, sy + jy, jt) for (sx, sy), (jx, jy, jt) in zip(slots_start, jitter,
                                                                        strict=True)]
    points = [leader[:2]] + [s[:2] for s in starts]
    for a in range(len(points)):
        for b in range(a + 1, len(points)):
            assume(math.dist(points[a], points[b]) >= 0.8)
    return starts


@settings(deadline=None,  # examples: the profile's (tests/conftest.py)
          suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(scenarios())
# Cases hypothesis found before line-of-sight guidance existed (see swarm/model/guidance.py):
@example(((0.0, 8.0, 0.0), (10.0, 3.0, 0.0), [(5.5, 4.5), (5.5, 6.5), (6.5, 5.5)],
          [(1.5, -1.0)], [(0.0, 0.0, 0.0)]))  # a U-shaped pocket trapped the follower
@example(((0.0, 6.0, 0.0), (10.0, 3.0, 0.0), [(5.5, 3.5), (6.5, 4.5)],
          [(1.0, -1.0)], [(0.0, 0.0, 0.0)]))  # squeezed between corner-touching cells
@example(((0.0, 6.0, 0.0), (10.0, 3.0, -1.0), [(5.5, 3.5), (5.5, 4.5)],
          [(3.0, -0.5)], [(0.0, 0.0, 0.0)]))  # stalled behind a 2-cell wall
@example(((0.0, 4.0, -1.5), (10.0, 5.0, 0.0), [(5.5, 5.5)],
          [(1.0, 0.0)], [(0.0, 0.0, 0.0)]))  # the leader's final swing clipped a cell
@example(((1.875, 4.5, 0.0), (10.0, 4.0, 1.0), [(5.5, 5.5)],
          [(1.0, 0.0)], [(0.0, 0.0, 0.0)]))  # backed up 8 m with the full law into a cell
@example(((1.9375, 4.5, 0.0), (10.0, 5.0, 0.0), [(5.5, 5.5)],
          [(2.0, 0.0)], [(0.0, 0.0, 0.0)]))  # turned round to its cell centre, into f1
@example(((0.0, 5.875, 0.0), (10.0, 5.875, 0.0), [(6.5, 6.5)],
          [(1.0, 0.0)], [(0.0, 0.0, 0.0)]))  # a straight run off the cell-centre line
@example(((0.0, 5.875, 0.0), (10.0, 5.875, 0.0), [(5.5, 6.5)],
          [(1.0, 0.0)], [(0.0, 0.0, 0.0)]))
@example(((0.96875, 4.5, 0.0), (10.0, 4.0, 0.0), [],
          [(2.0, 0.0)], [(0.0, 0.0, 0.0)]))  # leader drove back to its cell centre
def test_random_solvable_scenarios_converge_without_collision(case):
    leader, goal, cells, formation, jitter = case
    starts = check_solvable(leader, goal, cells, formation, jitter)
    doc = {"sim": {"max_time_s": 150.0}, "world": {"obstacles": [list(c) for c in cells]},
           "leader": {"start": list(leader), "goal": list(goal)},
           "followers": [{"start": list(s), "d": d, "phi": p}
                         for s, (d, p) in zip(starts, formation, strict=True)]}
    try:
        cfg = parse_config(doc)
    except ConfigError:
        assume(False)  # e.g. a start inside an obstacle: not a solvable scenario
    out = run_in_process(to_scenario(cfg), cfg.sim.seed, keep_trajectory=False)
    assert out.world.collisions == [], f"collision in {doc}"
    assert out.completed, f"no convergence in {doc}: {out.world.poses}"
    for rid, (dist, ang) in errors_of(to_scenario(cfg), out.world.poses).items():
        assert dist <= ACCURACY_M and ang <= ACCURACY_RAD, (rid, dist, ang)


#: The crossing hypothesis found with six followers (see the module docstring).
GAP_CROSSING = {
    "sim": {"max_time_s": 150.0},
    "world": {"obstacles": [[5.5, 5.5], [6.5, 4.5], [6.5, 6.5], [6.5, 8.5]]},
    "leader": {"start": [0.7101107744890119, 5.2, 0.0], "goal": [10.0, 8.5, -1.0667539729918754]},
    "followers": [
        {"start": [-1.4533060125266017, 3.8757757191523137, 0.0], "d": 2.3328166086721662,
         "phi": -0.37181175027715574},
        {"start": [-1.7690251955935807, 6.044854331890925, 0.0], "d": 2.3907960010241798,
         "phi": 0.32709165329843626},
        {"start": [0.08896349242049573, 6.532602622579257, 0.0], "d": 1.1,
         "phi": 0.9685469560644024},
        {"start": [0.24465017158528662, 4.314931399752257, -1.4927306422923843], "d": 1.0,
         "phi": -1.086641371830627},
        {"start": [-2.2461069393105424, 5.205, -0.3721450059799496], "d": 2.9562178330088438,
         "phi": 0.0},
        {"start": [-0.7898892255109881, 4.864404111406126, 2.8136290412525664], "d": 1.5,
         "phi": 0.0}]}


def test_a_crossing_in_a_gap_between_cells_still_collides():
    """A known limit of the law, pinned: f1, pushed up the gap between cells (5.5, 5.5)
    and (6.5, 6.5), and f5, drawn to its slot across that gap, touch at 31.65 s; the
    formation still forms. When a change to the law resolves it, this test fails:
    then the case belongs to the property above (an ``@example``) and
    docs/results.md's limit goes."""
    cfg = parse_config(GAP_CROSSING)
    out = run_in_process(to_scenario(cfg), cfg.sim.seed, keep_trajectory=False)
    assert [(c["a"], c["b"]) for c in out.world.collisions] == [("f1", "f5")]
    assert out.world.collisions[0]["time_s"] == pytest.approx(31.65)
    assert out.completed
