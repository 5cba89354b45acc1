import math

from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.model.kinematics import step_unicycle, wrap_angle

finite = st.floats(-10, 10, allow_nan=False)
speeds = st.floats(-1.0, 1.0, allow_nan=False)
rates = st.floats(-3.0, 3.0, allow_nan=False)


def euler(pose, v, w, dt, n=4000):
    x, y, th = pose
    h = dt / n
    for _ in range(n):
        x += v * math.cos(th) * h
        y += v * math.sin(th) * h
        th += w * h
    return x, y, th


@given(finite, finite, st.floats(-math.pi, math.pi), speeds, rates, st.floats(0.01, 0.5))
def test_exact_arc_matches_fine_euler(x, y, th, v, w, dt):
    exact = step_unicycle((x, y, th), v, w, dt)
    ref = euler((x, y, th), v, w, dt)
    assert math.isclose(exact[0], ref[0], abs_tol=1e-4)
    assert math.isclose(exact[1], ref[1], abs_tol=1e-4)
    assert abs(wrap_angle(exact[2] - ref[2])) < 1e-9


@given(finite, finite, st.floats(-math.pi, math.pi), speeds, st.floats(0.01, 0.5))
def test_straight_line_keeps_heading_and_travels_v_dt(x, y, th, v, dt):
    nx, ny, nth = step_unicycle((x, y, th), v, 0.0, dt)
    assert math.isclose(math.hypot(nx - x, ny - y), abs(v) * dt, abs_tol=1e-12)
    assert abs(wrap_angle(nth - th)) < 1e-12


@given(st.floats(-1e3, 1e3, allow_nan=False))
def test_wrap_angle_range_and_equivalence(a):
    w = wrap_angle(a)
    assert -math.pi <= w < math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


def test_full_circle_returns_to_start():
    pose = (1.0, 2.0, 0.3)
    for _ in range(100):
        pose = step_unicycle(pose, 0.5, 2 * math.pi / 10.0, 0.1)
    assert math.isclose(pose[0], 1.0, abs_tol=1e-9)
    assert math.isclose(pose[1], 2.0, abs_tol=1e-9)
    assert math.isclose(wrap_angle(pose[2] - 0.3), 0.0, abs_tol=1e-9)


_any_float = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                       st.sampled_from([0.0, -0.0, 0.5, -0.5, 0.3, -0.3, 1.2, -1.2]))


@settings(max_examples=300, deadline=None)
@given(st.tuples(_any_float, _any_float), st.tuples(_any_float, _any_float))
def test_world_clamps_each_command_as_max_of_min_does(leader_cmd, follower_cmd):
    """World.step's spelt-out clamp is max(-limit, min(limit, value)), NaN and -0.0 alike."""
    from swarm.config import load_config, to_scenario
    from swarm.model.world import World
    from tests.conftest import CONFIGS

    world = World.from_scenario(to_scenario(load_config(CONFIGS / "exp1.toml")))
    assert world.noise is None and world.drive is None  # what step applies is the clamp
    follower = next(r for r in world.poses if r != "leader")
    commands = {"leader": leader_cmd, follower: follower_cmd}
    applied = world.step(commands)
    for robot, (v, w) in commands.items():
        v_max, w_max = world.limits(robot)
        want = (max(-v_max, min(v_max, v)), max(-w_max, min(w_max, w)))
        assert repr(applied[robot]) == repr(want)  # repr tells -0.0 from 0.0, shows nan
