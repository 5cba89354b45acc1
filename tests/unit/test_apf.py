import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from swarm.model.apf import ApfParams, apf_command, apf_force

P = ApfParams(k_att=0.5, k_rep=0.05, eps0_obstacle=0.6, eps0_robot=0.8, v_max=0.6,
              omega_max=2.0, heading_gain=2.0, stop_tolerance=0.01)
NONE = np.empty((0, 2))
NO_ROBOTS = np.empty((0, 3))


@given(st.floats(-5, 5), st.floats(-5, 5))
def test_attraction_only_points_at_slot_with_k_att_gain(sx, sy):
    fx, fy = apf_force((0.0, 0.0, 0.0), (sx, sy), NONE, NO_ROBOTS, P)
    assert math.isclose(fx, 0.5 * sx, abs_tol=1e-12)
    assert math.isclose(fy, 0.5 * sy, abs_tol=1e-12)


def test_obstacle_repulsion_pushes_away_inside_eps0_only():
    obstacle = np.array([[1.5, 0.5]])  # square x 1..2, y 0..1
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
    other = np.array([[0.5, 0.0, 0.0]])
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
