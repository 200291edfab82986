"""Controller P: feedforward propagation of the initial shape, Eq. 1 for the body and Eq. 2 for the head."""

from __future__ import annotations

from dataclasses import dataclass

from snake_controllers.base import FloatArray
from snake_controllers.equations import eq2
from snake_controllers.observation import MOTORS, Observation
from snake_controllers.propagation import PropagatingController
from snake_core.config import spec


@dataclass(frozen=True)
class PParams:
    period: float = spec(8.0, unit="s", gt=0.0, le=600.0, doc="T of Eq. 1-2: time to pass the shape down one link")


class P(PropagatingController):
    """Section 2.2.1."""

    description = "P: feedforward propagation of the initial shape (Eq. 1-2, T = 8 s)"
    Params = PParams
    sensors = frozenset({MOTORS})

    def reset_head(self, theta: FloatArray) -> None:
        self.theta1_0 = self.head

    def head_goal(self, t_rel: float, dt: float, obs: Observation) -> float:
        return eq2(t_rel, self.period, self.theta1_0)
