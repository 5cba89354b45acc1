import math

from hypothesis import example, given, settings
from hypothesis import strategies as st

from swarm.model.apf import ApfParams, apf_command, apf_force
from swarm.model.obstacles import ObstacleIndex

P = ApfParams(k_att=0.5, k_rep=0.05, eps0_obstacle=0.6, eps0_robot=0.8, v_max=0.6,
              omega_max=2.0, heading_gain=2.0, stop_tolerance=0.01)
NONE = ObstacleIndex([])
NO_ROBOTS: list = []


@given(st.floats(-5, 5), st.floats(-5, 5))
def test_attraction_only_points_at_slot_with_k_att_gain(sx, sy):
    fx, fy = apf_force((0.0, 0.0, 0.0), (sx, sy), NONE, NO_ROBOTS, P)
    assert math.isclose(fx, 0.5 * sx, abs_tol=1e-12)
    assert math.isclose(fy, 0.5 * sy, abs_tol=1e-12)


def test_obstacle_repulsion_pushes_away_inside_eps0_only():
    obstacle = ObstacleIndex([[1.5, 0.5]])  # square x 1..2, y 0..1
    slot = (0.0, 0.5)
    near = apf_force((0.6, 0.5, 0.0), slot, obstacle, NO_ROBOTS, P)  # 0.4 m from the face
    far = apf_force((0.3, 0.5, 0.0), slot, obstacle, NO_ROBOTS, P)  # 0.7 m: outside ε0
    att_near = 0.5 * (0.0 - 0.6)
    assert near[0] < att_near  # extra push in −x
    assert math.isclose(far[0], 0.5 * (0.0 - 0.3))
    eps = 0.4
    expected = 0.05 * (1 / eps**3) * (1 / 0.6 - 1 / eps) * eps  # eq. 20 along −x
    assert math.isclose(near[0] - att_near, expected, rel_tol=1e-9)


def test_robot_repulsion_uses_centre_distance():
    other = [(0.5, 0.0, 0.0)]
    fx, _ = apf_force((0.0, 0.0, 0.0), (0.0, 0.0), NONE, other, P)
    assert fx < 0


@given(st.floats(-10, 10), st.floats(-10, 10), st.floats(-math.pi, math.pi))
def test_command_saturates(sx, sy, th):
    v, w = apf_command((0.0, 0.0, th), (sx, sy), NONE, NO_ROBOTS, P, 0.0)
    assert 0.0 <= v <= P.v_max + 1e-12
    assert abs(w) <= P.omega_max + 1e-12


def test_force_behind_means_turn_first():
    v, w = apf_command((0.0, 0.0, 0.0), (-3.0, 0.01), NONE, NO_ROBOTS, P, 0.0)
    assert v == 0.0 and abs(w) == P.omega_max
    plain = ApfParams(**{**P.__dict__, "speed_alignment": "none"})
    v, _ = apf_command((0.0, 0.0, 0.0), (-3.0, 0.01), NONE, NO_ROBOTS, plain, 0.0)
    assert v == P.v_max  # Algorithm 1 as printed drives on while turning


def test_in_slot_stops_then_aligns_with_leader():
    v, w = apf_command((1.0, 1.0, 0.0), (1.005, 1.0), NONE, NO_ROBOTS, P, 1.0)
    assert v == 0.0 and w > 0
    v, w = apf_command((1.0, 1.0, 1.0), (1.005, 1.0), NONE, NO_ROBOTS, P, 1.0)
    assert (v, w) == (0.0, 0.0)


def test_swirl_slides_round_a_wall_instead_of_stalling():
    """A slot straight behind a wall is a stall point of the pure field (swirl = 0)."""
    import math as m

    from swarm.model.apf import choose_swirl_sign
    from swarm.model.kinematics import step_unicycle

    wall = ObstacleIndex([[1.5, y + 0.5] for y in range(-2, 2)])  # x 1..2, y −2..2

    def run(params):
        pose, sign = (0.0, 0.0, 0.0), None
        for _ in range(2400):
            lean = choose_swirl_sign(pose, (3.5, 0.0), wall, params)
            sign = None if lean is None else (sign or lean)
            v, w = apf_command(pose, (3.5, 0.0), wall, [], params, 0.0, sign or 1.0)
            pose = step_unicycle(pose, v, w, 0.05)
        return m.hypot(3.5 - pose[0], pose[1])

    assert run(ApfParams(**{**P.__dict__, "swirl": 0.0})) > 2.0  # stalled behind the wall
    assert run(P) < 0.05


def test_obstacle_index_matches_brute_force():
    import random

    rnd = random.Random(1)
    cells = [[rnd.randrange(-5, 5) + 0.5, rnd.randrange(-5, 5) + 0.5] for _ in range(30)]
    idx = ObstacleIndex(cells)
    for _ in range(300):
        x, y = rnd.uniform(-7, 7), rnd.uniform(-7, 7)
        brute = min(m for m in (
            math.hypot(max(abs(x - cx) - 0.5, 0), max(abs(y - cy) - 0.5, 0)) for cx, cy in cells))
        assert math.isclose(idx.distance(x, y), brute, abs_tol=1e-12)
        near = idx.near(x, y, 1.3)
        assert sorted(round(d, 9) for *_, d in near) == sorted(
            round(d, 9) for d in (math.hypot(max(abs(x - cx) - 0.5, 0), max(abs(y - cy) - 0.5, 0))
                                  for cx, cy in set(map(tuple, cells))) if d <= 1.3)


def test_segment_clear():
    idx = ObstacleIndex([[1.5, 0.5]])
    assert not idx.segment_clear((0.0, 0.5), (3.0, 0.5), 0.1)
    assert idx.segment_clear((0.0, 1.3), (3.0, 1.3), 0.1)
    assert not idx.segment_clear((0.0, 1.05), (3.0, 1.05), 0.1)
    assert not idx.segment_clear((0.0, 2.0), (2.0, 0.0), 0.1)  # through the corner


def _segment_clear_by_box(idx, a, b, m):
    """The reference: every cell of the segment's bounding box, looked up."""
    from swarm.model.obstacles import _segment_hits_box

    dx, dy = b[0] - a[0], b[1] - a[1]
    for i in range(math.floor(min(a[0], b[0]) - m) - 1, math.floor(max(a[0], b[0]) + m) + 1):
        for j in range(math.floor(min(a[1], b[1]) - m) - 1,
                       math.floor(max(a[1], b[1]) + m) + 1):
            if (i, j) in idx.cells and _segment_hits_box(a[0], a[1], dx, dy, i - m, j - m,
                                                         i + 1.0 + m, j + 1.0 + m):
                return False
    return True


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.integers(-8, 8), st.integers(-8, 8)), min_size=1, max_size=40),
       st.tuples(st.floats(-10, 10), st.floats(-10, 10)),
       st.tuples(st.floats(-10, 10), st.floats(-10, 10)), st.floats(0.0, 1.0))
def test_segment_clear_scanning_the_cells_equals_the_box(occupied, a, b, m):
    """A long segment past few cells looks at the cells, not the box: same answer."""
    idx = ObstacleIndex([(i + 0.5, j + 0.5) for i, j in occupied])
    assert idx.segment_clear(a, b, m) == _segment_clear_by_box(idx, a, b, m)


def _near_by_every_cell_round(idx, x, y, radius):
    """ObstacleIndex.near as it was before the bounding box: every cell round the point."""
    out = []
    for i in range(math.floor(x - radius), math.floor(x + radius) + 1):
        px = min(max(x, i), i + 1.0)
        for j in range(math.floor(y - radius), math.floor(y + radius) + 1):
            if (i, j) in idx.cells:
                py = min(max(y, j), j + 1.0)
                d = math.hypot(x - px, y - py)
                if d <= radius:
                    out.append((px, py, d))
    return out


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.integers(-6, 6), st.integers(-6, 6)), max_size=12),
       st.floats(-12, 12), st.floats(-12, 12), st.floats(0.0, 4.0))
@example([(0, 0)], 2.0, 0.5, 1.0)  # x − r on the box's far edge: the cell ends there
@example([(0, 0)], 1.5, 0.5, 0.5)
@example([(0, 0)], -1.0, 0.5, 1.0)  # x + r on the box's near edge
@example([(0, 0)], math.nextafter(-1.0, -math.inf), 0.5, 1.0)  # and just past it
@example([(0, 0), (3, 3)], 0.5, 5.0, 1.0)  # y − r on the far edge
@example([(0, 0), (3, 3)], 0.5, -1.0, 1.0)
@example([], 0.0, 0.0, 1.0)  # no cells: the point inside the empty box's bounds
def test_near_skips_only_cells_outside_the_box_of_the_occupied_ones(cells, x, y, radius):
    idx = ObstacleIndex([(i + 0.5, j + 0.5) for i, j in cells])
    assert idx.near(x, y, radius) == _near_by_every_cell_round(idx, x, y, radius)


@settings(max_examples=300, deadline=None)
@given(st.tuples(st.floats(-5, 5), st.floats(-5, 5)),
       st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-3, 3)), max_size=30),
       st.sampled_from([0.8, 0.5, 2.0]))
def test_the_one_pass_robot_repulsion_is_the_general_ones_bit_for_bit(me, others, eps0):
    """Each robot at its centre distance through the general sum (as apf_force did)."""
    from swarm.model.apf import _repulsion, _robot_repulsion

    x, y = me
    points = [(o[0], o[1], math.hypot(o[0] - x, o[1] - y)) for o in others]
    assert _robot_repulsion(x, y, others, eps0, 0.05) == _repulsion(x, y, points, eps0, 0.05)
