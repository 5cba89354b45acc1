"""The RL environment (swarm.env, docs/integrations.md): PettingZoo's own checks, the
run's lockstep underneath (an env driven by a law's answers is the run, bit for bit,
under faults and noise), the reward and the ends of an episode, and the extra kept
optional."""

from __future__ import annotations

import math
import sys
import tomllib
import warnings

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from swarm.config import ConfigError, load_config, parse_config, to_scenario, with_law
from swarm.env import ObsLayout, PolicyLaw, observation_vector, parallel_env, policy_law
from swarm.model.laws.apf import ApfLaw
from swarm.model.laws.contract import LawError, Observation
from swarm.model.laws.registry import build_law
from swarm.model.obstacles import ObstacleIndex
from swarm.model.runtime import law_context
from swarm.model.scenario import Slot
from swarm.runner.inprocess import run_in_process
from tests.conftest import CONFIGS

EXP7 = CONFIGS / "exp7.toml"


def faulty(max_time_s: float = 15.0, seed: int = 3):
    """exp7 over lossy, late, jittery links, with pose and actuator noise: every draw
    hashed from the run seed."""
    doc = tomllib.loads(EXP7.read_text())
    doc["sim"] = {"max_time_s": max_time_s, "seed": seed}
    doc["faults"] = {"latency_s": 0.1, "jitter_s": 0.05, "dropout": 0.15}
    doc["noise"] = {"pose_sigma_m": 0.01, "heading_sigma_rad": 0.01, "v_sigma_mps": 0.01}
    return parse_config(doc, "faulty")


def episode_poses(env, act, seed):
    """Every tick's true poses (leader first, then the followers) of an episode in which
    ``act(env, agent, obs)`` gives each live agent's action; and the last infos."""
    obs, infos = env.reset(seed=seed)
    world = env.episode.lockstep.world
    ids = list(world.poses)
    poses = [[world.poses[r] for r in ids]]
    while env.agents:
        obs, _, _, _, infos = env.step({a: act(env, a, obs[a]) for a in env.agents})
        poses.append([world.poses[r] for r in ids])
    return np.array(poses), infos


# -- PettingZoo's checks ----------------------------------------------------------------

def test_pettingzoos_parallel_api_test_passes_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(parallel_env(faulty(10.0)), num_cycles=400)


def test_pettingzoos_parallel_seed_test_passes_on_a_faulty_noisy_run():
    parallel_seed_test(lambda: parallel_env(faulty(5.0)), num_cycles=200)


def test_the_seed_is_the_run_seed_same_seed_same_episode_another_another():
    env = parallel_env(faulty(5.0))
    still = lambda _env, _a, _o: (0.3, 0.2)  # noqa: E731
    a, _ = episode_poses(env, still, 11)
    b, _ = episode_poses(parallel_env(faulty(5.0)), still, 11)
    c, _ = episode_poses(env, still, 12)
    assert (a == b).all()
    assert a.shape == c.shape and not (a == c).all()  # the noise is the seed's
    env.reset(seed=11)
    assert env.run_seed == 11
    env.reset()
    assert env.run_seed == 12  # no seed: the next one


# -- the run underneath -----------------------------------------------------------------

def test_an_env_driven_by_the_apf_law_is_the_default_run_bit_for_bit():
    """The agents' actions are what the apf law answers to the Observation the episode
    built for them: the env is then the in-process run, tick for tick, faults, noise
    and all (the same links, observation, command path and clamp)."""
    cfg = faulty(15.0)
    sc = to_scenario(cfg)
    laws = {f: ApfLaw(robot_id=f, params={}, context=law_context(sc, f, sc.slot_of(f)))
            for f in sc.follower_ids}

    def apf(env, agent, _vector):
        obs = env.episode.observed[agent]  # None: nothing seen yet, the action unused
        return (0.0, 0.0) if obs is None else laws[agent].command(obs)

    poses, _ = episode_poses(parallel_env(cfg), apf, cfg.sim.seed)
    run = run_in_process(sc, cfg.sim.seed)
    assert (poses == run.trajectory.as_array()).all()


def test_a_policy_sees_in_a_run_what_it_saw_in_the_env():
    """The example's policy, run by the env on its vectors and as a law by the run
    (PolicyLaw, --law examples.rl_policy:Policy): the same trajectory bit for bit."""
    from examples.rl_policy import steer

    cfg = faulty(15.0)
    poses, _ = episode_poses(parallel_env(cfg), lambda _e, _a, v: steer(v), cfg.sim.seed)
    law_cfg = with_law(cfg, "examples.rl_policy:Policy")
    run = run_in_process(to_scenario(law_cfg), cfg.sim.seed)
    assert (poses == run.trajectory.as_array()).all()


def test_the_example_reaches_the_formation_and_prints_the_returns(capsys):
    from examples.rl_policy import main

    assert main([str(EXP7)]) == 0
    out = capsys.readouterr().out
    assert "converged" in out and out.count(": return -") == 4
    cfg = with_law(load_config(EXP7), "examples.rl_policy:Policy")
    run = run_in_process(to_scenario(cfg), cfg.sim.seed, keep_trajectory=False)
    assert run.completed and not run.world.collisions
    assert f"{run.ticks} steps, converged" in out  # the env's episode is the run


def test_a_scheduled_join_is_an_agent_from_its_tick_on():
    from examples.rl_policy import steer

    doc = tomllib.loads(EXP7.read_text())
    doc.pop("paper")
    doc["followers"].pop()
    doc["events"] = [{"at": 3.0, "join": {"id": "late", "start": [-2.5, 3.5, 0.0],
                                          "d": 2.5, "phi": -0.5236}}]
    cfg = parse_config(doc, "join")
    env = parallel_env(cfg)
    obs, _ = env.reset(seed=0)
    assert env.possible_agents == ["f1", "f2", "f3", "late"] and "late" not in env.agents
    joined = steps = 0
    while env.agents:
        obs, rewards, *_ = env.step({a: steer(obs[a]) for a in env.agents})
        steps += 1
        if not joined and "late" in env.agents:
            joined = steps
            assert "late" in obs and "late" in rewards  # from the step it is in the world
    assert joined == 60  # 3 s of 0.05 s ticks
    run = run_in_process(to_scenario(with_law(cfg, "examples.rl_policy:Policy")), 0)
    assert env.episode.lockstep.world.poses == run.world.poses and run.ticks == steps


# -- spaces, reward, ends ---------------------------------------------------------------

def test_every_observation_is_its_laws_vector_in_its_space_and_actions_in_the_limits():
    env = parallel_env(faulty(5.0))
    obs, _ = env.reset(seed=0)
    space = env.observation_space("f1")
    assert space is env.observation_space("f1") and space.shape == (env.layout.size,)
    # [apf] v_max, omega_max
    assert env.action_space("f2").high.tolist() == pytest.approx([0.6, 2.0])
    rng = np.random.default_rng(0)
    steps = 0
    while env.agents:
        for agent, vector in obs.items():
            assert vector.dtype == np.float32 and space.contains(vector), (agent, vector)
            # what a PolicyLaw builds from the Observation its law gets
            seen = env.episode.observed[agent]
            assert (vector == observation_vector(seen, env.layout)).all()
        obs, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        steps += 1
    assert steps > 50


def test_the_formation_ends_the_episode_terminated_and_the_reward_is_as_documented():
    from examples.rl_policy import steer

    env = parallel_env(EXP7, formation_weight=2.0, heading_weight=0.5, control_weight=0.1)
    obs, _ = env.reset(seed=0)
    last = None
    while env.agents:
        actions = {a: steer(obs[a]) for a in env.agents}
        obs, rewards, terms, truncs, infos = env.step(actions)
        w = env.episode.lockstep.world
        for a, (v, om) in actions.items():
            i = infos[a]
            expected = -(2.0 * i["formation_error_m"] + 0.5 * i["heading_error_rad"] +
                         0.1 * (min(abs(v) / 0.6, 1) ** 2 + min(abs(om) / 2.0, 1) ** 2))
            assert rewards[a] == pytest.approx(expected, rel=1e-12, abs=1e-12)
            assert i["formation_error_m"] == pytest.approx(w.distance_to_target(a))
        last = terms, truncs, infos
    terms, truncs, infos = last
    assert all(terms.values()) and not any(truncs.values())
    assert {i["ending"]["reason"] for i in infos.values()} == {"converged"}


def test_max_time_s_truncates_every_agent():
    env = parallel_env(EXP7, max_time_s=2.0)
    env.reset(seed=0)
    steps = 0
    while env.agents:
        _, _, terms, truncs, infos = env.step({a: (0.0, 0.0) for a in env.agents})
        steps += 1
    assert steps == 40 and all(truncs.values()) and not any(terms.values())
    assert infos["f1"]["ending"]["reason"] == "not converged after 2 s"


def test_a_collision_terminates_the_agent_with_the_penalty_and_parks_its_robot():
    env = parallel_env(EXP7, collision_penalty=7.0, max_time_s=60.0)
    env.reset(seed=0)
    hit = None
    while env.agents and hit is None:  # full speed ahead: f2 drives into the wall
        before = {a: env.episode.lockstep.world.poses[a] for a in env.agents}
        _, rewards, terms, _, infos = env.step({a: (0.6, 0.0) for a in env.agents})
        hit = next((a for a in terms if terms[a]), None)
    assert hit == "f2" and infos[hit]["collision"] == {"with": "obstacle"}
    assert hit not in env.agents and env.agents  # the others go on
    assert rewards[hit] < -7.0
    w = env.episode.lockstep.world
    parked = w.poses[hit]
    assert parked != before[hit]
    env.step({a: (0.6, 0.0) for a in env.agents})
    assert w.poses[hit] == parked and hit in env.episode.lockstep.parked


def test_an_action_that_is_no_command_is_a_law_fault_of_that_agent():
    env = parallel_env(EXP7)
    env.reset(seed=0)
    _, _, terms, _, infos = env.step({"f1": (math.nan, 0.0), "f2": (0.1, 0.0),
                                      "f3": (0.1, 0.0), "f4": (0.1, 0.0)})
    assert terms == {"f1": True, "f2": False, "f3": False, "f4": False}
    assert infos["f1"]["law_fault"] == "returned v = nan"
    assert env.agents == ["f2", "f3", "f4"]


def test_an_agent_left_out_of_the_actions_keeps_its_last_command():
    env = parallel_env(EXP7)
    env.reset(seed=0)
    env.step({a: (0.5, 0.0) for a in env.agents})
    x0 = env.episode.lockstep.world.poses["f1"][0]
    env.step({a: (0.5, 0.0) for a in env.agents if a != "f1"})
    assert env.episode.lockstep.world.poses["f1"][0] == pytest.approx(x0 + 0.5 * 0.05)


@pytest.mark.parametrize(("options", "message"), [
    ({"max_neighbors": 3}, "parallel_env: max_neighbors: unknown option (known: "),
    ({"max_obstacles": 2.0}, "parallel_env: max_obstacles: must be an integer from 0 to 64"),
    ({"collision_penalty": -1}, "parallel_env: collision_penalty: must be a finite number"),
    ({"max_time_s": 0}, "parallel_env: max_time_s: must be a number of seconds > 0"),
])
def test_a_bad_option_is_one_line(options, message):
    with pytest.raises(ConfigError) as err:
        parallel_env(EXP7, **options)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_bad_actions_and_seeds_are_one_line():
    env = parallel_env(EXP7)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step({})
    env.reset(seed=0)
    for actions, message in [({"f9": (0, 0)}, "step: actions: 'f9' is not a live agent"),
                             ({"f1": (0, 0, 1)}, "step: actions['f1']: want (v, omega)")]:
        with pytest.raises(ValueError) as err:
            env.step(actions)
        assert str(err.value).startswith(message)
    with pytest.raises(ConfigError, match="reset: seed: must be an integer >= 0"):
        env.reset(seed="1")
    with pytest.raises(ConfigError, match=r"nope\.toml: cannot read"):
        parallel_env("nope.toml")


# -- the observation vector -------------------------------------------------------------

def observation(me, poses, cells=(), reference="leader", d=1.0, phi=0.0, tick=5, seen=3):
    sc = to_scenario(load_config(EXP7))
    ctx = law_context(sc, "f1", Slot(d, phi, reference))
    from swarm.model.formation import formation_slot

    ref = poses[reference]
    return Observation(tick, tick * 0.05, 0.05, seen, "f1", me, reference, ref,
                       formation_slot(ref, d, phi), d, phi, ctx.limits, ctx.formation, 3.0,
                       {"f1": me, **poses}, ObstacleIndex(list(cells)))


def test_the_vector_is_in_the_agents_frame_nearest_first_masked_and_padded():
    layout = ObsLayout(max_neighbours=2, max_obstacles=2)
    me = (1.0, 1.0, math.pi / 2)  # facing +y: the agent's x is the map's +y
    poses = {"leader": (1.0, 3.0, math.pi / 2), "f2": (2.0, 1.0, math.pi),
             "f3": (1.0, 1.5, 0.0), "f4": (9.0, 9.0, 0.0)}
    vec = observation_vector(observation(me, poses, cells=[(1.5, -0.5)]), layout)
    at = {n: i for i, n in enumerate(layout.names())}
    assert vec.shape == (layout.size,) == (14 + 2 * 5 + 2 * 4,)
    assert vec[at["seen"]] == 1 and vec[at["age_s"]] == pytest.approx(0.1)
    assert vec[[at["x"], at["y"], at["sin"]]].tolist() == [1.0, 1.0, 1.0]
    assert vec[[at["ref_x"], at["ref_y"], at["ref_cos"]]] == pytest.approx([2.0, 0.0, 1.0])
    assert vec[[at["slot_x"], at["slot_y"]]] == pytest.approx([1.0, 0.0], abs=1e-6)
    # f3 (0.5 m ahead) before f2 (1 m to the right); the leader (2 m) left out; f4 beyond
    assert vec[at["nbr0_mask"]:at["nbr0_mask"] + 5] == pytest.approx([1, 0.5, 0, 0, -1],
                                                                     abs=1e-6)
    assert vec[at["nbr1_mask"]:at["nbr1_mask"] + 5] == pytest.approx([1, 0, -1, 0, 1],
                                                                     abs=1e-6)
    # the cell (1..2, -1..0): its nearest point (1, 0) is 1 m behind
    assert vec[at["obs0_mask"]:at["obs0_mask"] + 4] == pytest.approx([1, -1, 0, 1], abs=1e-6)
    assert not vec[at["obs1_mask"]:].any()  # an empty row is zeros


def test_nothing_seen_is_zeros():
    layout = ObsLayout()
    vec = observation_vector(None, layout)
    assert vec.shape == (layout.size,) and vec.dtype == np.float32 and not vec.any()


# -- a policy as a law ------------------------------------------------------------------

def test_a_policy_law_takes_the_layout_as_params_and_refuses_others():
    sc = to_scenario(load_config(EXP7))
    ctx = law_context(sc, "f1", sc.slot_of("f1"))
    seen = []
    Law = policy_law(lambda v: seen.append(v.shape) or (0.25, -0.5), "Seen")
    law = Law(robot_id="f1", params={"max_neighbours": 2, "max_obstacles": 0}, context=ctx)
    obs = observation((0.0, 0.0, 0.0), {"leader": (1.0, 0.0, 0.0)})
    assert law.command(obs) == (0.25, -0.5) and seen == [(14 + 10,)]
    assert isinstance(law, PolicyLaw) and Law.__name__ == "Seen"
    with pytest.raises(LawError, match="unknown parameter 'k'"):
        build_law("examples.rl_policy:Policy", "f1", {"k": 1}, ctx)
    with pytest.raises(LawError, match="max_obstacles: must be an integer from 0 to 64"):
        build_law("examples.rl_policy:Policy", "f1", {"max_obstacles": 2.5}, ctx)


# -- the extra stays optional (the pyproject side: tests/unit/test_extras.py) ----------

def test_a_missing_extra_is_one_line_naming_it(monkeypatch):
    import swarm.env

    monkeypatch.setitem(sys.modules, "pettingzoo", None)  # as if not installed
    monkeypatch.delitem(sys.modules, "swarm.env.parallel", raising=False)
    with pytest.raises(ImportError) as err:
        swarm.env.parallel_env  # noqa: B018
    assert str(err.value) == ("swarm.env.parallel_env needs pettingzoo, of the 'rl' extra: "
                              "pip install 'swarm[rl]'")
    assert swarm.env.PolicyLaw is PolicyLaw  # the law needs no extra
