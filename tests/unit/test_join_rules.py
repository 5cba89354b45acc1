import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarm.runner.join import AUTO_MIN_GAP_M, JoinError, auto_slot, default_joiner_id, parse_start


def slot_xy(d, phi):
    return (-d * math.cos(phi), d * math.sin(phi))


def test_auto_slot_is_behind_the_leader_first():
    d, phi = auto_slot({})
    assert math.isclose(d, 1.2) and phi == 0.0


@given(st.lists(st.tuples(st.floats(1.0, 4.0), st.floats(-1.2, 1.2)), max_size=8))
def test_auto_slot_keeps_its_distance_from_every_slot_and_the_leader(existing):
    slots = {f"f{i}": list(s) for i, s in enumerate(existing)}
    d, phi = auto_slot(slots)
    x, y = slot_xy(d, phi)
    assert math.hypot(x, y) >= AUTO_MIN_GAP_M - 1e-9
    for od, ophi in existing:
        ox, oy = slot_xy(od, ophi)
        assert math.hypot(x - ox, y - oy) >= AUTO_MIN_GAP_M - 1e-9


def test_parse_start():
    assert parse_start("-2.5,3.5,0") == (-2.5, 3.5, 0.0)
    for bad in ("1,2", "a,b,c", "1,2,nan"):
        with pytest.raises(JoinError, match="--start"):
            parse_start(bad)


def test_world_refuses_a_join_under_a_reserved_name_or_beyond_the_most_robots(monkeypatch):
    from swarm.config import load_config, to_scenario
    from swarm.model import lockstep as lockstep_module
    from tests.conftest import CONFIGS
    lockstep = lockstep_module.Lockstep(to_scenario(load_config(CONFIGS / "exp7.toml")), 0)
    free = (0.5, 9.5, 0.0)
    assert lockstep.spawn_refusal("f9", free) is None
    assert lockstep.spawn_refusal("world", free).startswith("'world' is a reserved name")
    assert lockstep.spawn_refusal("f1", free) == "a robot named 'f1' is already in the run"
    monkeypatch.setattr(lockstep_module, "MAX_ROBOTS", 5)  # exp7 has 5
    assert lockstep.spawn_refusal("f9", free) == \
        "the run has 5 robots with those still to join, the most one run may have"


def exp7_with_f5(tmp_path, at, start):
    """exp7's scenario with a join of the config: f5 at ``at`` s, at ``start``."""
    from swarm.config import load_config, to_scenario
    from tests.conftest import CONFIGS
    path = tmp_path / "exp7-join.toml"
    path.write_text((CONFIGS / "exp7.toml").read_text() + f'\n[[events]]\nat = {at}\n'
                    f'join = {{ id = "f5", start = {list(start)}, d = 3.0, phi = 0.0 }}\n')
    return to_scenario(load_config(path))


def test_world_counts_the_joins_still_to_come_and_keeps_their_names(monkeypatch, tmp_path):
    """A scheduled join has a name and a place in the run before its tick: a hand join
    may take neither (world would add the same robot twice, or pass the most robots)."""
    from swarm.model import lockstep as lockstep_module
    lockstep = lockstep_module.Lockstep(exp7_with_f5(tmp_path, 10.0, (0.5, 9.5, 0.0)), 0)
    free = (0.5, 8.5, 0.0)
    assert lockstep.spawn_refusal("f5", free) == \
        "'f5' is a scheduled join of this run (at t = 10 s)"
    assert lockstep.spawn_refusal("f9", free) is None
    monkeypatch.setattr(lockstep_module, "MAX_ROBOTS", 6)  # exp7's 5 and f5 to come
    assert lockstep.spawn_refusal("f9", free) == \
        "the run has 6 robots with those still to join, the most one run may have"


# before tick 0 has begun (f5 is added with tick 0), and in tick 0 (f5 comes with tick 1)
@pytest.mark.parametrize(("at", "begun"), [(0.0, False), (0.05, True)])
def test_world_refuses_a_start_where_a_robot_is_added_at_the_same_tick(at, begun, tmp_path):
    """Two joins that reach world within one tick are added together: the second may
    not start on the first, nor on a join of the config due when they are added."""
    from swarm.model.lockstep import Lockstep
    from swarm.model.scenario import Slot
    lockstep = Lockstep(exp7_with_f5(tmp_path, at, (0.5, 7.5, 0.0)), 0)
    if begun:
        lockstep.begin_tick()
    free = (0.5, 9.5, 0.0)
    lockstep.spawn("f9", free, Slot(1.0, 0.0))
    assert lockstep.spawn_refusal("f8", free) == "start (0.5, 9.5) collides with f9"
    assert lockstep.spawn_refusal("f8", (0.5, 7.5, 0.0)) == \
        "start (0.5, 7.5) collides with f5"
    assert lockstep.spawn_refusal("f8", (0.5, 8.5, 0.0)) is None


def test_world_refuses_a_slot_the_formation_could_never_settle_in():
    from swarm.config import load_config, to_scenario
    from swarm.model.lockstep import Lockstep
    from swarm.model.scenario import Slot
    from tests.conftest import CONFIGS
    lockstep = Lockstep(to_scenario(load_config(CONFIGS / "exp7.toml")), 0)
    free = (0.5, 9.5, 0.0)
    assert lockstep.spawn_refusal("f9", free, Slot(1.0, 0.0)) is None
    assert "is outside the map" in lockstep.spawn_refusal("f9", free, Slot(1e308, 0.0))
    # the slot whose place at the goal (10.5, 6.5, 0.767) is the wall's cell (5.5, 5.5)
    d, phi = math.hypot(5.0, 1.0), 0.767 - math.atan2(1.0, 5.0)
    assert "is inside an obstacle" in lockstep.spawn_refusal("f9", free, Slot(d, phi))


@pytest.mark.parametrize("name", ["exp1", "exp6"])
def test_auto_slots_are_ones_world_would_take(name):
    """A dozen ``--slot auto`` joins in a row each get a slot clear of the map's edge
    and obstacles at the goal (without the map the 8th of exp1 and the 11th of exp6
    landed in an obstacle, and world refused them)."""
    from swarm.config import load_config, to_scenario
    from swarm.model.controllers import map_indexes
    from swarm.model.formation import slot_refusal
    from swarm.runner.join import JoinOptions, choose_slot
    from tests.conftest import CONFIGS
    sc = to_scenario(load_config(CONFIGS / f"{name}.toml"))
    obstacles, _grid = map_indexes(sc.map)
    slots = {f.id: [f.slot.d, f.slot.phi] for f in sc.followers}
    for n in range(12):
        snap = type("Snap", (), {"slots": dict(slots), "parked": ()})()
        slot = choose_slot(JoinOptions("run", (0.0, 0.0, 0.0), auto_slot=True), snap,
                           f"j{n}", sc)
        assert slot_refusal(sc.leader_goal, slot.d, slot.phi, sc.map.bounds, obstacles,
                            sc.map.robot_radius_m) is None, (n, slot)
        slots[f"j{n}"] = [slot.d, slot.phi]


def test_a_joiner_without_an_id_takes_no_name_of_the_run_nor_of_a_join_to_come():
    assert default_joiner_id(["leader", "f1"], []) == "j1"
    assert default_joiner_id(["leader", "j1"], ["j2"]) == "j3"
