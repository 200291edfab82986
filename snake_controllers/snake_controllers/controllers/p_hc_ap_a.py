"""Controller P+HC+AP(A): Eq. 5 with the small active-pushing speed sigma = 0.013 rad/s."""

from __future__ import annotations

from dataclasses import dataclass

from snake_controllers.controllers.active_pushing import HeadConformationActivePushing, PHcApParams
from snake_core.config import spec


@dataclass(frozen=True)
class PHcApAParams(PHcApParams):
    sigma: float = spec(0.013, unit="rad/s", ge=0.0, le=1.0, doc="sigma_i of Eq. 5 (variant A: small)")


class PHcApA(HeadConformationActivePushing):
    """Section 2.2.5, variant A."""

    description = "P+HC+AP(A): head conformation (Eq. 3) and small active pushing (Eq. 5, sigma = 0.013 rad/s)"
    Params = PHcApAParams
