"""Controller P+HC+AP shared by variants A and B: Eq. 3 head, Eq. 1 body plus the pushing term of Eq. 5."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from snake_controllers.base import ControllerError, FloatArray
from snake_controllers.controllers.p_hc import HeadConformation, PHcParams
from snake_controllers.equations import GravityPitch, eq5_push_rate, eq5_sum
from snake_controllers.observation import CONTACT, IMU, MOTORS, Observation
from snake_core.config import spec
from snake_core.fsr import G

# Eq. 5 prints G_j = 2.94 N (j = 1..9) and G_10 = 5.88 N; config/robot.yaml's masses carry them, so the
# controller and the twin use one number (docs/twin.md, "Masses and lengths").
PAPER_WEIGHTS = (2.94,) * 9 + (5.88,)


@dataclass(frozen=True)
class PHcApParams(PHcParams):
    alpha: float = spec(0.08, unit="1/(N^2*m)", ge=0.0, le=100.0, doc="alpha of Eq. 5")
    n_a: int = spec(0, ge=0, le=9, doc="links anterior to joint i in the Eq. 5 sum")
    n_p: int = spec(2, ge=0, le=9, doc="links posterior to joint i in the Eq. 5 sum")
    weight: tuple[float, ...] = spec(
        [], unit="N", ge=0.0, le=100.0, doc="G_j of Eq. 5 for j = 1..10; empty: robot.links.mass[j] * g"
    )
    sigma: float = spec(0.013, unit="rad/s", ge=0.0, le=1.0, doc="sigma_i of Eq. 5: active pushing speed")
    gravity_pitch: GravityPitch = spec(
        "link_j", doc="pitch in G_j cos(phi): link j (physically consistent) or the printed j+1 (docs/controllers.md)"
    )


class HeadConformationActivePushing(HeadConformation):
    """Section 2.2.5; sigma = 0 gives exactly P+HC."""

    sensors = frozenset({MOTORS, CONTACT, IMU})

    def configure(self) -> None:
        given = self.params.weight
        if given and len(given) != self.robot.n_pitch:
            raise ControllerError(
                f"weight: {len(given)} entries; G_1..G_{self.robot.n_pitch} needs {self.robot.n_pitch}"
            )
        # G_j is link j's weight: links 1..10 carry wheels 2..10 and the module (docs/conventions.md)
        self.weight = np.asarray(given if given else np.asarray(self.robot.links.mass[1:]) * G, dtype=float)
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
