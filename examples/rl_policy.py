"""From a policy to a run: a scripted policy in the RL environment, then as a law.

    python examples/rl_policy.py                  # an episode of exp7: each agent's return
    swarm up configs/exp7.toml --in-process --law examples.rl_policy:Policy
    swarm up configs/exp7.toml --law examples.rl_policy:Policy      # one process a robot

(from the repository's folder: a module:attr law is looked up there too). The
environment needs the rl extra (pip install 'swarm[rl]'); the law does not.

Nothing is trained here: steer() is a proportional controller on the slot, in the
agent's frame, pushed off the cells and robots its observation vector holds. A
trained policy takes its place with the same signature (a network's forward pass
on the same vector); ``Policy = policy_law(steer)`` is all it takes to run it.
Layout of the vector: docs/integrations.md, "RL environment".
"""

from __future__ import annotations

import math
import sys

from swarm.env import ObsLayout, policy_law

#: The layout the environment and the law use by default (6 neighbours, 6 cells).
LAYOUT = ObsLayout()
AT = {name: i for i, name in enumerate(LAYOUT.names())}
NEIGHBOURS = [AT[f"nbr{i}_mask"] for i in range(LAYOUT.max_neighbours)]
CELLS = [AT[f"obs{j}_mask"] for j in range(LAYOUT.max_obstacles)]


def push(vector, rows, reach_m, gain):
    """The sum of pushes (x, y in the agent's frame) away from each row's point
    closer than ``reach_m`` (the edge of a cell, or the centre of a robot)."""
    px = py = 0.0
    for at in rows:
        if vector[at] == 0.0:  # rows are nearest first: the rest are empty
            break
        x, y = vector[at + 1], vector[at + 2]
        r = math.hypot(x, y)
        if 1e-6 < r < reach_m:
            k = gain * (1.0 / r - 1.0 / reach_m) / r
            px, py = px - k * x, py - k * y
    return px, py


def steer(vector):
    """The policy: observation vector -> (v m/s, ω rad/s)."""
    vector = vector.tolist()  # Python floats: cheaper to index than a numpy array
    if vector[AT["seen"]] == 0.0:
        return 0.0, 0.0
    sx, sy = vector[AT["slot_x"]], vector[AT["slot_y"]]
    rho = math.hypot(sx, sy)
    if rho < 0.005:  # in the slot: face the way its reference faces
        return 0.0, 2.0 * math.atan2(vector[AT["ref_sin"]], vector[AT["ref_cos"]])
    gx, gy = sx / max(rho, 1.0), sy / max(rho, 1.0)  # towards the slot, at most 1
    for rows, reach_m, gain in ((CELLS, 0.8, 0.8), (NEIGHBOURS, 0.9, 0.3)):
        dx, dy = push(vector, rows, reach_m, gain)
        gx, gy = gx + dx, gy + dy
    heading_err = math.atan2(gy, gx)
    speed = min(0.6, 0.8 * rho) * max(0.0, math.cos(heading_err))
    return speed, max(-2.0, min(2.0, 2.5 * heading_err))


#: The follower law: swarm up CONFIG --law examples.rl_policy:Policy
Policy = policy_law(steer, "Policy")


def episode(config="configs/exp7.toml", seed=0, **options):
    """One episode of ``config`` with steer() for every agent: (each agent's return,
    the last infos, the number of steps)."""
    from swarm.env import parallel_env

    env = parallel_env(config, **options)
    obs, infos = env.reset(seed=seed)
    returns = dict.fromkeys(env.agents, 0.0)
    steps = 0
    while env.agents:
        obs, rewards, _, _, infos = env.step({a: steer(obs[a]) for a in env.agents})
        steps += 1
        for agent, reward in rewards.items():
            returns[agent] += reward
    return returns, infos, steps


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    config = argv[0] if argv else "configs/exp7.toml"
    returns, infos, steps = episode(config)
    ending = next(iter(infos.values()))["ending"]
    print(f"{config}: {steps} steps, {ending['reason']}")
    for agent, total in returns.items():
        print(f"  {agent}: return {total:.2f}")
    return 0 if ending["completed"] else 1


if __name__ == "__main__":
    sys.exit(main())
