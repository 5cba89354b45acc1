import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.model.gotopose import GoToPoseGains, LeaderController, eq15_violations, go_to_pose
from swarm.model.kinematics import step_unicycle, wrap_angle

GAINS = GoToPoseGains(k_rho=0.5, k_alpha=1.5, k_beta=-0.4, v_max=0.3, omega_max=1.0,
                      waypoint_radius=0.3, goal_tolerance_m=0.01, goal_tolerance_rad=0.01)


@pytest.mark.parametrize(("k", "broken"), [
    ((0.5, 1.5, -0.4), []),
    ((0.0, 1.5, -0.4), ["k_rho"]),
    ((0.5, 1.5, 0.1), ["k_beta"]),
    ((0.5, 0.4, -0.4), ["k_alpha"]),
])
def test_eq15_conditions(k, broken):
    problems = eq15_violations(*k)
    assert [p.split()[0] for p in problems] == broken


def drive(ctrl, pose, dt=0.05, max_t=200.0):
    turned = 0.0
    for k in range(int(max_t / dt)):
        v, w = ctrl.command(pose)
        if ctrl.arrived:
            return pose, k * dt, turned
        turned += abs(w) * dt
        pose = step_unicycle(pose, v, w, dt)
    return pose, math.inf, turned


@settings(max_examples=60, deadline=None)
@given(st.floats(-4, 4), st.floats(-4, 4), st.floats(-math.pi, math.pi),
       st.floats(-math.pi, math.pi))
def test_reaches_goal_pose_from_anywhere(x, y, th, goal_th):
    if math.hypot(x, y) < 0.05:
        x += 0.5
    ctrl = LeaderController([(x, y), (0.0, 0.0)], goal_th, GAINS)
    pose, t, turned = drive(ctrl, (x, y, th))
    assert t < math.inf, f"did not arrive, ended at {pose}"
    assert math.hypot(pose[0], pose[1]) <= 0.01
    assert abs(wrap_angle(pose[2] - goal_th)) <= 0.01
    # no spinning: total rotation stays within a few half-turns
    assert turned < 3 * math.pi


def test_goal_behind_is_reached_backwards_without_spinning():
    ctrl = LeaderController([(0.0, 0.0), (-2.0, 0.0)], 0.0, GAINS)
    _pose, t, turned = drive(ctrl, (0.0, 0.0, 0.0))
    assert t < 60
    assert turned < 0.2  # a forward-only law would have to turn round twice (2π)
    assert ctrl.reverse is True


def test_reverse_law_is_forward_law_mirrored():
    v, w = go_to_pose((0, 0, 0), (-1, 0, 0), GAINS, reverse=True)
    assert v < 0 and abs(w) < 1e-12


def test_waypoints_visited_in_order():
    wps = [(0, 0), (3, 0), (3, 3), (6, 3)]
    ctrl = LeaderController(wps, 0.0, GAINS)
    pose = (0.0, 0.0, 0.0)
    seen = []
    for _ in range(8000):
        v, w = ctrl.command(pose)
        seen.append(ctrl.index)
        if ctrl.arrived:
            break
        pose = step_unicycle(pose, v, w, 0.05)
    assert ctrl.arrived
    assert seen == sorted(seen) and seen[-1] == 2
    # the intermediate heading is the direction of the next segment
    assert math.isclose(ctrl.targets[0][2], math.pi / 2)
