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
    assert lockstep.spawn_refusal("f9", free, Slot(3.5, 0.0)) is None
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


def test_world_refuses_a_slot_within_the_repulsion_range_of_anothers(tmp_path):
    """Slots are exclusive: a join onto (or near) the slot of a follower of the config,
    of a join still to come, of one spawned for the next tick, of a parked robot, or the
    leader's place, is refused with a reason naming the robot (an attacker's join onto
    f2's slot was taken: the two fought, 0.38 m apart, and the run never converged)."""
    from swarm.model.lockstep import Lockstep
    from swarm.model.scenario import Slot
    lockstep = Lockstep(exp7_with_f5(tmp_path, 30.0, (0.5, 9.5, 0.0)), 0)
    free = (0.5, 8.5, 0.0)
    assert lockstep.spawn_refusal("j1", free, Slot(1.0, 0.0)) == (
        "its slot (d = 1 m, phi = 0 rad) is 0.00 m from f2's slot (d = 1 m, phi = 0 rad); "
        "slots must be 0.8 m apart")
    assert lockstep.spawn_refusal("j1", free, Slot(0.5, 0.0)) == \
        "its slot (d = 0.5 m, phi = 0 rad) is closer than 0.8 m to the leader"
    assert "from f5's slot" in lockstep.spawn_refusal("j1", free, Slot(3.3, 0.1))
    assert lockstep.spawn_refusal("j1", free, Slot(4.0, 0.0)) is None  # 1.0 m from f5's
    lockstep.spawn("j1", free, Slot(4.0, 0.0))
    assert "from j1's slot" in lockstep.spawn_refusal("j2", (0.5, 7.5, 0.0), Slot(4.2, 0.0))
    lockstep.park("f3")  # a parked robot keeps its slot
    assert "from f3's slot" in lockstep.spawn_refusal("j2", (0.5, 7.5, 0.0), Slot(2.0, 0.1))


def test_auto_slots_keep_clear_of_every_slot_world_holds(tmp_path):
    """``--slot auto`` picks only slots world takes: clear of the config's followers and
    of its joins still to come (which are not in world's snapshot yet)."""
    from swarm.model.lockstep import Lockstep
    from swarm.model.scenario import Slot
    from swarm.runner.join import JoinOptions, choose_slot
    sc = exp7_with_f5(tmp_path, 30.0, (0.5, 9.5, 0.0))
    lockstep = Lockstep(sc, 0)
    slots = {f.id: [f.slot.d, f.slot.phi] for f in sc.followers}  # no f5: it is to come
    for n in range(12):
        snap = type("Snap", (), {"slots": dict(slots), "parked": ()})()
        slot = choose_slot(JoinOptions("run", (0.0, 0.0, 0.0), auto_slot=True), snap,
                           f"j{n}", sc)
        start = (0.5 + n % 6, 0.5 + n // 6, 0.0)
        assert lockstep.spawn_refusal(f"j{n}", start, slot) is None, (n, slot)
        lockstep.spawn(f"j{n}", start, Slot(slot.d, slot.phi))
        slots[f"j{n}"] = [slot.d, slot.phi]


def secure_run_folder(tmp_path):
    """The folder of a ``--secure`` run (run r1, its run.json and secrets: f1 and two
    spare joiner identities), with no run behind it."""
    import json

    from swarm.bus.identities import make_identities
    from swarm.bus.security import run_roles, write_configs
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text(json.dumps({"run_id": "r1", "secure": True,
                                              "endpoint": "tls/127.0.0.1:7447"}))
    roles = run_roles(["f1"], joiners=2)
    make_identities(run / "secrets", list(roles))
    write_configs(run / "secrets", "tls/127.0.0.1:7447", roles, "r1")
    return run


def test_a_spare_identity_is_handed_out_to_another_host_as_a_folder_of_its_own(tmp_path,
                                                                                capsys):
    """What one person on another host needs, and nothing else; the identity is marked
    handed out in the run's folder, where world looks (it takes a spawn only from one
    handed out); a join with --zenoh-config uses it."""
    import json
    import stat

    import zenoh

    from swarm.bus.security import ISSUED_DIR
    from swarm.cli import main
    run = secure_run_folder(tmp_path)
    out = tmp_path / "for-ada"
    assert main(["join", str(run), "--hand-out", str(out)]) == 0
    assert "handed out j1 into" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == ["ca.pem", "j1.json5", "j1.key", "j1.pem"]
    assert stat.S_IMODE(out.stat().st_mode) == 0o700
    assert all(stat.S_IMODE(p.stat().st_mode) == 0o600 for p in out.iterdir())
    conf = json.loads((out / "j1.json5").read_text())["transport"]["link"]["tls"]
    assert conf["connect_certificate"] == str((out / "j1.pem").resolve())
    zenoh.Config.from_file(str(out / "j1.json5"))
    assert (run / "secrets" / ISSUED_DIR / "j1").exists()
    assert main(["join", str(run), "--hand-out", str(out)]) == 2  # not an empty folder
    assert not (run / "secrets" / ISSUED_DIR / "j2").exists()  # nothing handed out then
    assert main(["join", str(run), "--hand-out", str(tmp_path / "b")]) == 0
    assert main(["join", str(run), "--hand-out", str(tmp_path / "c")]) == 2
    assert "every spare joiner identity of this run has been handed out" in \
        capsys.readouterr().err


def test_a_plain_join_never_takes_an_identity_whose_robot_is_in_the_run(tmp_path):
    """A plain join handed an identity whose robot is in the run (parked or driven) goes
    no further: its spawn would drive that robot, slot unchecked. Seen in a review: a
    join that lost j1 to a ``--id j1`` one gave back the mark the winner's robot went on
    under, and the next plain join was handed j1. ``--id`` still drives its robot."""
    from types import SimpleNamespace

    from swarm.bus.messages import Snapshot
    from swarm.runner.join import JoinIdentity, plain_hand_out_in_use

    def snap(poses: dict, parked: tuple = ()) -> Snapshot:
        return Snapshot(1.0, 20, "r1", "", poses, {}, parked, ())

    pose = (0.0, 0.0, 0.0)
    handed = JoinIdentity("j1.json5", "j1", tmp_path)
    plain, by_id = SimpleNamespace(robot=None), SimpleNamespace(robot="j1")
    assert plain_hand_out_in_use(plain, handed, snap({"leader": pose, "j1": pose}))
    assert plain_hand_out_in_use(plain, handed, snap({"leader": pose}, parked=("j1",)))
    assert not plain_hand_out_in_use(plain, handed, snap({"leader": pose}))
    assert not plain_hand_out_in_use(by_id, JoinIdentity("j1.json5", "j1", None),
                                     snap({"leader": pose, "j1": pose}))
    assert not plain_hand_out_in_use(plain, JoinIdentity(None, None),  # a plain run's
                                     snap({"leader": pose, "j1": pose}))


def test_a_plain_join_with_every_identity_out_names_those_world_gave_back(tmp_path):
    """The plain join's refusal when none is left says which identities world gave back
    (their robots parked), which only ``--id`` takes."""
    from types import SimpleNamespace

    from swarm.bus.security import ISSUED_DIR, hand_out, mark_returned
    from swarm.runner.join import identity
    run = secure_run_folder(tmp_path)
    assert [hand_out(run / "secrets"), hand_out(run / "secrets")] == ["j1", "j2"]
    mark_returned(run / "secrets" / ISSUED_DIR, "j1")
    with pytest.raises(JoinError, match=r"j1 came back, whose robots are in the run "
                                        r"\(only --id jN"):
        identity(SimpleNamespace(zenoh_config=None, robot=None, target=str(run)))
