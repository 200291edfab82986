"""Controller P+HC-τ: current control of every controlled joint by Eq. 4, torque = k_tau * current."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from snake_controllers.base import Controller, FloatArray, Goals, shape_settled
from snake_controllers.equations import eq4
from snake_controllers.observation import MOTORS, Observation
from snake_core.config import spec
from snake_core.signals import MODE_CURRENT


@dataclass(frozen=True)
class PHcTauParams:
    head_current: float = spec(0.016, unit="A", ge=0.0, le=3.3, doc="|I_head| of Eq. 4")
    head_direction: Literal["down", "up"] = spec(
        "down",
        doc="sign of I_head: 'down' bends the head toward the terrain (Section 2.2.3), i.e. -|I_head| "
        "since positive current lifts the head (docs/conventions.md); 'up' sends +|I_head|",
    )
    kp: float = spec(-0.53, unit="A/rad", ge=-10.0, le=0.0, doc="K_P of Eq. 4; negative drives theta_i to theta_{i-1}")
    duration: float = spec(
        72.0,
        unit="s",
        gt=0.0,
        doc="earliest time the propagation can be finished (9 periods of 8 s); it is once the measured shape "
        "has settled, since Eq. 4 has no clock of its own",
    )


class PHcTau(Controller):
    """Section 2.2.3; joint angles are the measured ones, so the shape yields to external forces."""

    description = "P+HC-τ: torque-based head conformation and propagation by motor current (Eq. 4)"
    Params = PHcTauParams
    sensors = frozenset({MOTORS})

    def configure(self) -> None:
        sign = -1.0 if self.params.head_direction == "down" else 1.0
        self.i_head = sign * self.params.head_current

    def on_reset(self, t0: float, theta: FloatArray) -> None:
        self.currents = eq4(theta, self.n, self.i_head, self.params.kp)

    def compute(self, t: float, dt: float, obs: Observation) -> Goals:
        self.currents = eq4(obs.theta, self.n, self.i_head, self.params.kp)
        # Eq. 4 propagates only as far as the body yields: a clock alone does not say the shape has passed
        self._finished = t - self.t0 >= self.params.duration and shape_settled(obs.theta[: self.n])
        return Goals(MODE_CURRENT, self.currents)
