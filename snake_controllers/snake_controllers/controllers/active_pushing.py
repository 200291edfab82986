"""Controller P+HC+AP shared by variants A and B: Eq. 3 head, Eq. 1 body plus the pushing term of Eq. 5."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from snake_controllers.base import FloatArray
from snake_controllers.controllers.p_hc import HeadConformation, PHcParams
from snake_controllers.equations import GravityPitch, eq5_push_rate, eq5_sum
from snake_controllers.observation import CONTACT, IMU, MOTORS, Observation
from snake_core.config import spec

PAPER_WEIGHTS = [2.94] * 9 + [5.88]


@dataclass(frozen=True)
class PHcApParams(PHcParams):
    alpha: float = spec(0.08, unit="1/(N^2*m)", ge=0.0, le=100.0, doc="alpha of Eq. 5")
    n_a: int = spec(0, ge=0, le=9, doc="links anterior to joint i in the Eq. 5 sum")
    n_p: int = spec(2, ge=0, le=9, doc="links posterior to joint i in the Eq. 5 sum")
    weight: tuple[float, ...] = spec(
        PAPER_WEIGHTS, unit="N", ge=0.0, le=100.0, length=10, doc="G_j of Eq. 5 for j = 1..10"
    )
    sigma: float = spec(0.013, unit="rad/s", ge=0.0, le=1.0, doc="sigma_i of Eq. 5: active pushing speed")
    gravity_pitch: GravityPitch = spec(
        "link_j", doc="pitch in G_j cos(phi): link j (physically consistent) or the printed j+1 (docs/controllers.md)"
    )


class HeadConformationActivePushing(HeadConformation):
    """Section 2.2.5; sigma = 0 gives exactly P+HC."""

    sensors = frozenset({MOTORS, CONTACT, IMU})

    def configure(self) -> None:
        self.weight = np.asarray(self.params.weight, dtype=float)
        self.push: FloatArray = np.zeros(self.n)

    def extra_rate(self, obs: Observation) -> FloatArray:
        p = self.params
        push = np.zeros(self.n)
        for i in range(2, self.n + 1):
            total = eq5_sum(i, obs.torque, obs.force, obs.link_pitch, self.weight, p.n_a, p.n_p, p.gravity_pitch)
            push[i - 1] = eq5_push_rate(total, p.alpha, p.sigma)
        self.push = push
        return push

    def status_values(self) -> dict[str, float]:
        values = super().status_values()
        values["max_push_rate"] = float(np.max(np.abs(self.push))) if self.push.size else 0.0
        return values
