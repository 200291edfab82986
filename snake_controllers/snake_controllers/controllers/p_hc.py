"""Controller P+HC: the head keeps its wheel's force near F-bar by Eq. 3; the body propagates by Eq. 1."""

from __future__ import annotations

from dataclasses import dataclass

from snake_controllers.equations import eq3
from snake_controllers.observation import CONTACT, MOTORS, Observation
from snake_controllers.propagation import PropagatingController, Snapshot
from snake_core.config import spec


@dataclass(frozen=True)
class PHcParams:
    period: float = spec(8.0, unit="s", gt=0.0, le=600.0, doc="T of Eq. 1")
    gain: float = spec(0.4, unit="rad/(s*N)", ge=0.0, le=10.0, doc="k_1 of Eq. 3")
    target_force: float = spec(0.25, unit="N", ge=0.0, le=20.0, doc="F-bar of Eq. 3: desired head wheel force")
    max_force_error: float = spec(0.25, unit="N", gt=0.0, le=20.0, doc="Delta F_max of Eq. 3: speed limit")
    snapshot: Snapshot = spec("goal", doc="theta(nT) of Eq. 1 from the commanded (goal) or measured angles")


class HeadConformation(PropagatingController):
    """Eq. 3 integrated each tick from the head goal; shared with P+HC+AP."""

    def head_goal(self, t_rel: float, dt: float, obs: Observation) -> float:
        p = self.params
        rate = eq3(float(obs.force[0]), p.gain, p.target_force, p.max_force_error)
        # the integrator stops at the joint limits, so a long loss of contact cannot wind it up
        return min(max(self.head + dt * rate, self.robot.joint_limits.lower[0]), self.robot.joint_limits.upper[0])


class PHc(HeadConformation):
    """Section 2.2.2."""

    description = "P+HC: head conformation to the head wheel's force (Eq. 3) with propagation (Eq. 1)"
    Params = PHcParams
    sensors = frozenset({MOTORS, CONTACT})
