"""From a policy to a run, end to end (docs/integrations.md, "RL environment"): the
example's policy, an episode in the environment, then ``swarm up CONFIG --law
examples.rl_policy:Policy`` with one process a robot, each follower process calling
the policy on the vector it builds: the same run, tick for tick."""

from __future__ import annotations

import json

from examples.rl_policy import episode
from swarm.env import parallel_env
from tests.conftest import CONFIGS
from tests.integration.helpers import assert_poses_equal_in_process, run_swarm


def test_the_policy_of_the_env_runs_distributed_as_a_law(tmp_path):
    out = tmp_path / "run"
    done = run_swarm("up", str(CONFIGS / "exp7.toml"), "--law", "examples.rl_policy:Policy",
                     "--out", str(out), timeout=240)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    result = json.loads((out / "result.json").read_text())
    assert result["completed"] and not result["collisions"]

    from examples.rl_policy import steer

    env = parallel_env(CONFIGS / "exp7.toml")
    obs, _ = env.reset(seed=result["seed"])
    steps = 0
    while env.agents:
        obs, *_ = env.step({a: steer(obs[a]) for a in env.agents})
        steps += 1
    assert result["ticks"] == steps
    final = {r["id"]: r["final_pose"] for r in result["robots"]}
    assert final == {r: list(p) for r, p in env.episode.lockstep.world.poses.items()}
    assert_poses_equal_in_process(out / "run.mcap", out / "config.toml")  # its law in it
    assert episode(CONFIGS / "exp7.toml")[2] == steps
