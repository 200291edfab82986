"""Controller P+HC+AP(B): Eq. 5 with the large active-pushing speed sigma = 0.039 rad/s."""

from __future__ import annotations

from dataclasses import dataclass

from snake_controllers.controllers.active_pushing import HeadConformationActivePushing, PHcApParams
from snake_core.config import spec


@dataclass(frozen=True)
class PHcApBParams(PHcApParams):
    sigma: float = spec(0.039, unit="rad/s", ge=0.0, le=1.0, doc="sigma_i of Eq. 5 (variant B: large)")


class PHcApB(HeadConformationActivePushing):
    """Section 2.2.5, variant B."""

    description = "P+HC+AP(B): head conformation (Eq. 3) and large active pushing (Eq. 5, sigma = 0.039 rad/s)"
    Params = PHcApBParams
