"""Key expressions: one run = one prefix ``swarm/<run>/``.

- ``clock``: tick k, sim time t_k and every robot's pose of tick k (world);
  a controller needs this one message per tick
- ``pose/<robot>``: the same pose, per robot, for loggers and tools (world)
- ``cmd/<robot>``: (v, ω) for tick k (the robot's controller)
- ``path/<robot>``: the planned path (planner)
- ``event/<kind>``: collision, done, ...
- ``plan``: queryable, the planner answers path requests
- ``snapshot``, ``spawn``: queryables of world, for late joiners
- liveliness ``alive/<role>/<robot>``: who is there
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Keys:
    run: str

    @property
    def prefix(self) -> str:
        return f"swarm/{self.run}"

    @property
    def all(self) -> str:
        return f"{self.prefix}/**"

    @property
    def clock(self) -> str:
        return f"{self.prefix}/clock"

    def pose(self, robot: str = "*") -> str:
        return f"{self.prefix}/pose/{robot}"

    def cmd(self, robot: str = "*") -> str:
        return f"{self.prefix}/cmd/{robot}"

    def path(self, robot: str = "leader") -> str:
        return f"{self.prefix}/path/{robot}"

    def event(self, kind: str = "*") -> str:
        return f"{self.prefix}/event/{kind}"

    @property
    def plan(self) -> str:
        return f"{self.prefix}/plan"

    @property
    def snapshot(self) -> str:
        """Queryable (world): map, formation, current poses, tick, effective config."""
        return f"{self.prefix}/snapshot"

    @property
    def spawn(self) -> str:
        """Queryable (world): add a robot; answers ok or a refusal with its reason."""
        return f"{self.prefix}/spawn"

    def alive(self, role: str = "*", robot: str = "*") -> str:
        return f"{self.prefix}/alive/{role}/{robot}"

    @property
    def alive_all(self) -> str:
        return f"{self.prefix}/alive/**"

    def leaf(self, key: str) -> list[str]:
        """The parts of ``key`` after the run prefix (e.g. ['pose', 'f1'])."""
        return key[len(self.prefix) + 1:].split("/")
