"""Shape propagation of Eq. 1 with a head law, shared by P, P+HC and P+HC+AP."""

from __future__ import annotations

from abc import abstractmethod
from typing import Literal

import numpy as np

from snake_controllers.base import Controller, FloatArray, Goals, shape_settled
from snake_controllers.equations import eq1, period_index
from snake_controllers.observation import Observation
from snake_core.signals import MODE_POSITION

Snapshot = Literal["goal", "measured"]


class PropagatingController(Controller):
    """Joints 2..n follow Eq. 1 between period boundaries; the head (joint 1) follows ``head_goal``.

    theta(nT) of Eq. 1 is, by default, the shape this controller commanded at the boundary, so the
    propagation is exactly Eq. 1 whatever the servos lag; ``snapshot: measured`` samples the joint
    readings there instead. Params must provide ``period``.
    """

    snapshot_source: Snapshot = "goal"

    def on_reset(self, t0: float, theta: FloatArray) -> None:
        self.period = float(self.params.period)
        self.snapshot_source = getattr(self.params, "snapshot", "goal")
        self.n_period = 0
        self.snapshot: FloatArray = theta[: self.n].copy()
        self.head = float(theta[0])
        # active pushing of Eq. 5 adds to Eq. 1 within a period; folded into the next snapshot
        self.offset: FloatArray = np.zeros(self.n)
        self.reset_head(theta)

    def reset_head(self, theta: FloatArray) -> None:
        """Initialise the head law's state from the initial angles."""

    @abstractmethod
    def head_goal(self, t_rel: float, dt: float, obs: Observation) -> float:
        """theta_1 goal at ``t_rel`` s after the start."""

    def extra_rate(self, obs: Observation) -> FloatArray | None:
        """Additional speed of joints 1..n added to Eq. 1 (Eq. 5); None for none."""
        return None

    def compute(self, t: float, dt: float, obs: Observation) -> Goals:
        t_rel = t - self.t0
        self.head = self.head_goal(t_rel, dt, obs)
        extra = self.extra_rate(obs)
        if extra is not None:
            self.offset[1:] += dt * extra[1:]
        target = period_index(t_rel, self.period)
        while self.n_period < target:
            # at (n+1)T Eq. 1 has carried theta_{i-1}(nT) into joint i
            if self.snapshot_source == "measured":
                new = obs.theta[: self.n].astype(float)
            else:
                new = np.empty(self.n)
                new[1:] = self.snapshot[:-1] + self.offset[1:]
            new[0] = self.head
            self.snapshot = new
            self.offset[:] = 0.0
            self.n_period += 1
        goal = eq1(t_rel, self.n_period, self.period, self.snapshot) + self.offset
        goal[0] = self.head
        # P's shape is straight after n periods; a head law that is still conforming (Eq. 3, 5) keeps
        # bending the body, so the propagation has finished only once the shape is settled too
        self._finished = self.n_period >= self.n and shape_settled(goal)
        return Goals(MODE_POSITION, goal)

    def status_values(self) -> dict[str, float]:
        return {"period_index": float(self.n_period), "head_goal": self.head}
