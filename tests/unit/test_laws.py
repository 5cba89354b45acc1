"""The follower-law contract (docs/laws.md): the registry, the built-in laws on
hand-computed cases, the apf law's equality with the pre-contract controller,
and the framework's check of what a law gives."""

from __future__ import annotations

import math
import sys
import textwrap
from types import SimpleNamespace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.config import ConfigError, load_config, parse_config, to_scenario
from swarm.model import plugins
from swarm.model.controllers import FollowerController
from swarm.model.laws.contract import Observation
from swarm.model.laws.driver import command_refusal
from swarm.model.laws.lphi import lphi_velocity
from swarm.model.obstacles import ObstacleIndex
from swarm.model.runtime import follower_driver
from tests.conftest import CONFIGS

#: A map with no obstacle: the leader at the origin facing +x, two followers.
OPEN = {
    "leader": {"start": [0.0, 0.0, 0.0], "goal": [5.0, 0.0, 0.0]},
    "followers": [
        {"start": [-1.3, -0.6, 0.0], "d": 1.0, "phi": 0.0},
        {"start": [0.5, 1.2, 0.0], "d": 1.0, "phi": math.pi / 2},
    ],
}


def scenario(laws=None, **follower0):
    doc = {**OPEN, "followers": [{**OPEN["followers"][0], **follower0}, OPEN["followers"][1]]}
    if laws is not None:
        doc["laws"] = laws
    return to_scenario(parse_config(doc, "test.toml"))


def first_command(sc, robot="f1"):
    """The command of ``robot``'s law at tick 0, from every robot's start."""
    poses = {"leader": sc.leader_start, **{f.id: f.start for f in sc.followers}}
    return follower_driver(sc, robot)(0, 0.0, 0, poses)


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    """A module ``plugin_laws`` on sys.path with a class law, a factory and bad ones."""
    (tmp_path / "plugin_laws.py").write_text(textwrap.dedent("""
        class Still:
            def __init__(self, *, robot_id, params):
                if params.get("gain", 1.0) < 0:
                    raise ValueError("gain must be >= 0")
                self.seen = None
            def command(self, obs):
                self.seen = obs
                return 0.0, 0.0

        def make(*, robot_id, params, context):
            law = Still(robot_id=robot_id, params=params)
            law.context = context
            return law

        def not_a_law(*, robot_id, params):
            return 42
    """))
    (tmp_path / "broken_laws.py").write_text("import no_such_module_anywhere\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    for name in ("plugin_laws", "broken_laws"):
        sys.modules.pop(name, None)


# -- the registry ------------------------------------------------------------------
def test_a_builtin_name_builds_the_builtin():
    law = follower_driver(scenario(law="lphi"), "f1").law
    assert type(law).__name__ == "LPhiLaw"


def test_module_attr_builds_a_class_and_a_factory_with_context(plugin):
    sc = scenario(law="plugin_laws:Still")
    assert type(follower_driver(sc, "f1").law).__name__ == "Still"
    made = follower_driver(scenario(law="plugin_laws:make"), "f1").law
    assert made.context.robot_id == "f1" and made.context.slot.d == 1.0


def test_an_entry_point_of_the_group_is_found(plugin, monkeypatch):
    point = SimpleNamespace(name="still", value="plugin_laws:Still",
                            load=lambda: __import__("plugin_laws").Still)
    monkeypatch.setattr(plugins, "entry_points",
                        lambda group: [point] if group == "swarm.laws" else [])
    assert type(follower_driver(scenario(law="still"), "f1").law).__name__ == "Still"


@pytest.mark.parametrize(("follower", "laws", "key", "words"), [
    ({"law": "nope"}, None, "followers[0].law", "unknown law 'nope'"),
    ({"law": "broken_laws:Law"}, None, "followers[0].law",
     "cannot import broken_laws: ModuleNotFoundError"),
    ({"law": "plugin_laws:Missing"}, None, "followers[0].law", "has no Missing"),
    ({"law": "plugin_laws:not_a_law"}, None, "followers[0].law", "no command(obs) method"),
    ({"law": "plugin_laws:Still", "law_params": {"gain": -1.0}}, None, "followers[0].law",
     "ValueError: gain must be >= 0"),
    ({"law": "lphi", "law_params": {"k9": 1.0}}, None, "followers[0].law",
     "lphi: unknown parameter 'k9'"),
    ({"law": "lphi", "law_params": {"k1": -1.0}}, None, "followers[0].law",
     "'k1' must be finite and > 0"),
    ({}, {"default": "consensus", "params": {"consensus": {"k_ref": "x"}}}, "laws.default",
     "'k_ref' must be a float"),
    ({"law_params": {"k_att": True}}, None, "followers[0].law_params",
     "'k_att' must be a float"),
])
def test_a_law_that_cannot_be_had_is_one_line_naming_the_key(plugin, follower, laws, key,
                                                             words):
    with pytest.raises(ConfigError) as err:
        scenario(laws, **follower)
    text = str(err.value)
    assert text.startswith(f"test.toml: {key}: ") and words in text, text
    assert "\n" not in text


def test_a_module_in_the_current_folder_is_found(tmp_path, monkeypatch):
    (tmp_path / "here_laws.py").write_text(
        "class L:\n    def __init__(self, **kw): pass\n"
        "    def command(self, obs): return 0.0, 0.0\n")
    monkeypatch.chdir(tmp_path)
    try:
        assert type(follower_driver(scenario(law="here_laws:L"), "f1").law).__name__ == "L"
        assert str(tmp_path) not in sys.path  # looked up there, not added for good
    finally:
        sys.modules.pop("here_laws", None)


def test_laws_params_apply_to_every_follower_of_that_law_and_own_params_on_top():
    sc = scenario({"default": "lphi", "params": {"lphi": {"k1": 0.5, "k2": 0.7}}},
                  law_params={"k1": 0.9})
    assert dict(sc.followers[0].law.params) == {"k1": 0.9, "k2": 0.7}
    assert dict(sc.followers[1].law.params) == {"k1": 0.5, "k2": 0.7}


# -- references ----------------------------------------------------------------------
@pytest.mark.parametrize(("refs", "key", "words"), [
    (["f2", "f1"], "followers[0].reference", "cycle: f1 -> f2 -> f1"),
    (["f1", None], "followers[0].reference", "cannot keep formation on itself"),
    (["f9", None], "followers[0].reference", "'f9' is no robot of [[followers]]"),
])
def test_a_bad_reference_is_one_line(refs, key, words):
    doc = {**OPEN, "followers": [{**f, **({"reference": r} if r else {})}
                                 for f, r in zip(OPEN["followers"], refs, strict=True)]}
    with pytest.raises(ConfigError, match=r"^test\.toml: " + key.replace("[", r"\[")
                       .replace("]", r"\]") + ": .*" + words.replace("[", r"\[")
                       .replace("]", r"\]")):
        parse_config(doc, "test.toml")


def test_the_chain_config_keeps_formation_on_the_one_before():
    sc = to_scenario(load_config(CONFIGS / "chain.toml"))
    assert sc.reference_map() == {"f1": "leader", "f2": "f1", "f3": "f2", "f4": "f3"}
    poses = {"leader": (0.0, 0.0, 0.0), "f1": (-1.0, 0.0, 0.5), "f2": (-3.0, 0.0, 0.0),
             "f3": (-4.0, 0.0, 0.0), "f4": (-5.0, 0.0, 0.0)}
    seen = follower_driver(sc, "f2", law=None)
    law = seen.law
    calls = []
    law.command = lambda obs: calls.append(obs) or (0.0, 0.0)
    seen(3, 0.15, 3, poses)
    obs = calls[0]
    assert obs.reference_id == "f1" and obs.reference == poses["f1"]
    assert obs.slot == (-1.0 - 1.5 * math.cos(0.5), -1.5 * math.sin(0.5))


# -- the built-ins on hand-computed cases -----------------------------------------------
def test_lphi_on_a_hand_computed_case():
    """Reference at the origin heading 0, slot d = 1, φ = 0, b = 0.3 (l_d = 0.7,
    ψ_d = π), the point at (−1, −0.6): l = 1.16619, ψ = −2.60117, ψ_d − ψ wraps to
    −0.54042; with k₁ = k₂ = 0.5, u = 0.5 (0.7 − l) e_l + 0.5 l (−0.54042) e_ψ,
    e_l = (−0.85749, −0.51450), e_ψ = (0.51450, −0.85749): u = (0.03775, 0.39014);
    v = u_x (θ = 0), ω = u_y / b = 1.30047."""
    ux, uy = lphi_velocity((-1.0, -0.6), (0.0, 0.0, 0.0), 0.7, math.pi, 0.5, 0.5,
                           (0.0, 0.0, 0.0))
    assert (ux, uy) == pytest.approx((0.03775, 0.39014), abs=2e-5)
    v, omega = first_command(scenario(law="lphi", law_params={"k1": 0.5, "k2": 0.5}))
    assert (v, omega) == pytest.approx((0.03775, 1.30047), abs=1e-4)


def test_lphi_feedforward_adds_the_reference_velocity():
    """With the point on its target the error terms vanish: u is ṗ_ref alone."""
    ux, uy = lphi_velocity((-0.7, 0.0), (0.0, 0.0, 0.0), 0.7, math.pi, 1.0, 1.0,
                           (0.2, 0.0, 0.0))
    assert (ux, uy) == pytest.approx((0.2, 0.0), abs=1e-12)


def test_consensus_on_a_hand_computed_case():
    """δ_1 = (−0.7, 0), ξ_1 = q_1 − δ_1 = (−1, −0.6) − δ_1 = (−0.3, −0.6); f2's slot
    (1, π/2) gives δ_2 = (0.3, 1), ξ_2 = (0.8, 1.2) − δ_2 = (0.5, 0.2). With k_ref = 0.5,
    k_c = 0.2: u = 0.5 (0 − ξ_1) + 0.2 (ξ_2 − ξ_1) = (0.15, 0.3) + (0.16, 0.16) =
    (0.31, 0.46); v = 0.31, ω = 0.46 / 0.3."""
    sc = scenario(law="consensus", law_params={"k_ref": 0.5, "k_c": 0.2})
    assert first_command(sc) == pytest.approx((0.31, 0.46 / 0.3), abs=1e-9)
    alone = scenario(law="consensus", law_params={"k_ref": 0.5, "k_c": 0.0})
    assert first_command(alone) == pytest.approx((0.15, 0.3 / 0.3), abs=1e-9)


@pytest.mark.parametrize("law", ["lphi", "consensus"])
def test_in_its_slot_a_builtin_turns_onto_its_references_heading_then_stops(law):
    sc = scenario(law=law)
    driver = follower_driver(sc, "f1")
    turned = driver(0, 0.0, 0, {"leader": (0.0, 0.0, 0.0), "f1": (-1.0, 0.0, 0.3),
                                "f2": (0.0, 1.0, 0.0)})
    assert turned[0] == 0.0 and turned[1] == pytest.approx(-0.6)  # heading_gain 2 × −0.3
    still = driver(1, 0.05, 1, {"leader": (0.0, 0.0, 0.0), "f1": (-1.0, 0.0, 0.0),
                                "f2": (0.0, 1.0, 0.0)})
    assert still == (0.0, 0.0)


# -- the apf law is the pre-contract controller, bit for bit ---------------------------
coordinate = st.floats(-6.0, 6.0, allow_nan=False)
pose = st.tuples(coordinate, coordinate, st.floats(-math.pi, math.pi))


@settings(max_examples=150, deadline=None)
@given(st.lists(pose, min_size=2, max_size=12), st.sampled_from(["exp3", "exp7"]))
def test_apf_through_the_contract_equals_the_follower_controller(others, exp):
    sc = to_scenario(load_config(CONFIGS / f"{exp}.toml"))
    robot = sc.followers[0].id
    poses = {"leader": (others[0][0] + 4.0, others[0][1] + 6.0, others[0][2])}
    for k, p in enumerate(others[1:]):
        poses[robot if k == 0 else f"r{k}"] = (p[0] + 4.0, p[1] + 6.0, p[2])
    old = FollowerController.for_robot(sc, robot)
    new = follower_driver(sc, robot)
    for tick in range(3):  # the swirl sign is state: a few ticks, same answers
        assert new(tick, tick * sc.dt_s, tick, poses) == old.command(poses)


# -- the framework's check of a command ------------------------------------------------
@pytest.mark.parametrize(("out", "words"), [
    ((0.1, 0.2), None), ([0, 1], None), ((math.nan, 0.0), "v = nan"),
    ((0.0, math.inf), "omega = inf"), ("go", "not (v, omega)"), ((1.0, 2.0, 3.0), "not (v"),
    ((True, 0.0), "v = True, not a number"), (None, "returned None"),
])
def test_what_a_law_returns_is_checked(out, words):
    refusal = command_refusal(out)
    assert (refusal is None) if words is None else (words in refusal)


def test_an_observation_is_read_only_and_computes_neighbours_when_read():
    obs = Observation(0, 0.0, 0.05, 0, "f1", (0.0, 0.0, 0.0), "leader", (1.0, 0.0, 0.0),
                      (0.0, 0.0), 1.0, 0.0, (0.6, 2.0), {}, 2.0,
                      {"leader": (1.0, 0.0, 0.0), "f1": (0.0, 0.0, 0.0),
                       "f2": (0.0, 2.5, 0.0), "f3": (-1.0, -1.0, 0.0)},
                      ObstacleIndex([(0.5, 1.5)]))
    assert "neighbours" not in obs.__dict__
    assert list(obs.neighbours) == ["leader", "f3"]  # within 2 m, in order, not itself
    assert [round(p[2], 6) for p in obs.obstacles] == [1.0]
    with pytest.raises(AttributeError):
        obs.me = (1.0, 1.0, 1.0)


def test_a_chain_followers_target_and_errors_are_against_its_reference():
    from swarm.model.world import World

    sc = to_scenario(load_config(CONFIGS / "chain.toml"))
    w = World.from_scenario(sc)
    w.poses.update({"leader": (0.0, 0.0, 0.0), "f1": (-1.5, 0.0, 0.4),
                    "f2": (-1.5 - 1.5 * math.cos(0.4), -1.5 * math.sin(0.4), 0.4)})
    assert w.distance_to_target("f2") == pytest.approx(0.0, abs=1e-12)  # behind f1, not L
    assert w.follower_settled("f2") and not w.follower_settled("f1")  # f1 faces 0.4 ≠ 0
    dist, angle = w.errors()["f2"]
    assert (dist, angle) == pytest.approx((0.0, 0.0), abs=1e-12)
