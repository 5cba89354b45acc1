"""Key expressions: one run = one prefix ``swarm/<run>/``.

- ``clock``: tick k, sim time t_k and every robot's pose of tick k (world);
  a controller needs this one message per tick
- ``poses``: every robot's pose of tick k with its notes, one message a tick for
  the recorder (world); the log keeps its notes as ``notes`` (a channel of the
  log only), the clock holding the positions
- ``cmd/<robot>``: (v, ω) for tick k (the robot's controller), to world
- ``cmds``: the commands world took in, relayed in one message a tick for the
  recorder, which logs every command of tick k in one ``cmds`` record (world)
- ``path/<robot>``: the planned path (planner)
- ``event/<kind>``: collision, done, ...
- ``state/<owner>``: a snapshot of world's (``state/world``) or a controller's state,
  at the snapshot ticks, for the log (world, each controller)
- ``lockstep/end``: the run's last tick, once it is over, for the controllers (world)
- ``lockstep/view``: a clock now and then (wall time), for the launcher's live view
  (world)
- ``plan``: queryable, the planner answers path requests
- ``snapshot``, ``spawn/<robot>``: queryables of world, for late joiners
- liveliness ``alive/<role>/<robot>``: who is there
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Keys:
    """The key expressions of one run.

    ``run``: the run's name; every key lies under ``swarm/<run>/``.
    """

    run: str

    @property
    def prefix(self) -> str:
        """The run prefix ``swarm/<run>``, no trailing slash."""
        return f"swarm/{self.run}"

    @property
    def all(self) -> str:
        """Every key of the run: ``swarm/<run>/**``."""
        return f"{self.prefix}/**"

    @property
    def clock(self) -> str:
        """Tick k, sim time t_k (s) and every robot's pose of tick k (world)."""
        return f"{self.prefix}/clock"

    def pose(self, robot: str = "*") -> str:
        """A robot's pose (x m, y m, θ rad) per tick: a channel of logs of layout 1 (the
        recorder wrote it from world's ``poses``), on the bus of none; ``*`` for all."""
        return f"{self.prefix}/pose/{robot}"

    @property
    def notes(self) -> str:
        """What world noted of each robot's pose of the tick, one record a tick: a
        channel of the log (the recorder writes it from world's ``poses``), not of the
        bus (swarm.logs.layout)."""
        return f"{self.prefix}/notes"

    @property
    def poses(self) -> str:
        """Every robot's pose of the tick with its notes, one message a tick (world)."""
        return f"{self.prefix}/poses"

    def cmd(self, robot: str = "*") -> str:
        """A robot's command (v m/s, ω rad/s) for tick k, from its controller; ``*`` for all."""
        return f"{self.prefix}/cmd/{robot}"

    @property
    def cmds(self) -> str:
        """The commands world took in since its last ``cmds``, for the recorder (world)."""
        return f"{self.prefix}/cmds"

    def path(self, robot: str = "leader") -> str:
        """A robot's planned path, waypoints in m (planner); the leader's by default."""
        return f"{self.prefix}/path/{robot}"

    @property
    def end(self) -> str:
        """The run's last tick, once it is over, for the controllers (world)."""
        return f"{self.prefix}/lockstep/end"

    @property
    def view(self) -> str:
        """World's clock at most every ``swarm.nodes.world.VIEW_EVERY_S`` of wall time,
        for the launcher's live view (world)."""
        return f"{self.prefix}/lockstep/view"

    def event(self, kind: str = "*") -> str:
        """Events of ``kind`` (collision, done, ...); ``*`` for every kind."""
        return f"{self.prefix}/event/{kind}"

    def state(self, owner: str = "*") -> str:
        """A snapshot of ``owner``'s state (``world``, or a controller's robot), in parts,
        at the snapshot ticks; ``*`` for every owner."""
        return f"{self.prefix}/state/{owner}"

    @property
    def plan(self) -> str:
        """Queryable (planner): answers path requests."""
        return f"{self.prefix}/plan"

    @property
    def snapshot(self) -> str:
        """Queryable (world): map, formation, current poses, tick, effective config."""
        return f"{self.prefix}/snapshot"

    def spawn(self, robot: str = "*") -> str:
        """Queryable (world): add robot ``robot`` (``*``: world's queryable for all);
        answers ok or a refusal with its reason. The robot is the key's, so that the
        ACL can grant each identity the spawn of its own robot only."""
        return f"{self.prefix}/spawn/{robot}"

    def alive(self, role: str = "*", robot: str = "*") -> str:
        """Liveliness token of ``robot`` in ``role``: who is there; ``*`` for any."""
        return f"{self.prefix}/alive/{role}/{robot}"

    @property
    def alive_all(self) -> str:
        """Every liveliness token of the run: ``alive/**``."""
        return f"{self.prefix}/alive/**"

    def rejected(self, node: str = "*") -> str:
        """``rejected/<node>``: how many payloads ``node`` refused (every node)."""
        return f"{self.prefix}/rejected/{node}"

    def leaf(self, key: str) -> list[str]:
        """The parts of ``key`` after the run prefix (e.g. ['pose', 'f1'])."""
        return key[len(self.prefix) + 1:].split("/")
