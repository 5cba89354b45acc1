"""A policy as a follower law: what it was trained on is what it sees in a run.

:class:`PolicyLaw` is a law (docs/laws.md) that turns each tick's
:class:`Observation` into the environment's observation vector, with the same
function (:func:`swarm.env.observation.observation_vector`), hands it to the
policy and returns its (v, ω). So ``swarm up CONFIG --law mypkg:Policy`` runs a
policy trained on ``swarm.env.parallel_env(CONFIG)`` in-process or distributed,
where each follower process calls it; what the law does with a bad answer (an
exception, NaN, three numbers) is any law's: a law fault.

Two ways to have one::

    class Policy(PolicyLaw):                  # a class of your own
        def act(self, vector):
            return float(k * vector[10]), float(k * vector[11])

    Policy = policy_law(my_callable)          # a callable: vector -> (v, ω)

Its parameters (``[laws.params."mypkg:Policy"]`` or a follower's ``law_params``)
are the layout's, ``max_neighbours`` and ``max_obstacles`` (they must be those it
was trained with), and those a subclass adds to :attr:`PolicyLaw.PARAMS`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np

from swarm.env.observation import ObsLayout, observation_vector
from swarm.model.laws.contract import Command, LawContext, Observation, check_params

#: A policy: an observation vector -> (v m/s, ω rad/s), as two numbers.
PolicyFn = Callable[[np.ndarray], Any]


class PolicyLaw:
    """A follower law that asks a policy for its command, given the observation vector.

    A subclass overrides :meth:`act`; :attr:`PARAMS` (name -> default) are the
    parameters it takes, checked as the built-ins' are (unknown names and wrong types
    are refused, so the run does not start). ``self.params`` holds their values,
    ``self.context`` the law's :class:`LawContext`.
    """

    PARAMS: ClassVar[Mapping[str, Any]] = {"max_neighbours": ObsLayout.max_neighbours,
                                           "max_obstacles": ObsLayout.max_obstacles}

    def __init__(self, *, robot_id: str, params: Mapping[str, Any],
                 context: LawContext | None = None) -> None:
        self.robot_id = robot_id
        self.context = context
        self.params = check_params(type(self).__name__, params, self.PARAMS)
        # check_params gives numbers as floats; a count of rows is an integer
        self.layout = ObsLayout(*(_whole(self.params[k])
                                  for k in ("max_neighbours", "max_obstacles")))

    def act(self, vector: np.ndarray) -> Any:
        """The policy: the observation vector (float32) -> (v m/s, ω rad/s)."""
        raise NotImplementedError(f"{type(self).__name__} defines no act(vector)")

    def command(self, obs: Observation) -> Command:
        """The policy's answer for this tick's observation vector, as two floats."""
        v, omega = self.act(observation_vector(obs, self.layout))
        return float(v), float(omega)


def _whole(value: Any) -> Any:
    return int(value) if isinstance(value, float) and value.is_integer() else value


def policy_law(policy: PolicyFn, name: str | None = None) -> type[PolicyLaw]:
    """A :class:`PolicyLaw` class whose :meth:`~PolicyLaw.act` is ``policy``."""

    def act(self: PolicyLaw, vector: np.ndarray) -> Any:
        return policy(vector)

    cls_name = name or getattr(policy, "__name__", "Policy")
    return type(cls_name, (PolicyLaw,), {"act": act, "__doc__": policy.__doc__})
