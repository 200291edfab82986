"""Controller P+BC(B): the backbone method with Delta_SCP = 0.035 mm, a small degree of conformation."""

from __future__ import annotations

from dataclasses import dataclass

from snake_controllers.controllers.p_bc import BackboneConformation, PBcParams
from snake_core.config import spec


@dataclass(frozen=True)
class PBcBParams(PBcParams):
    delta_scp: float = spec(0.035e-3, unit="m", ge=0.0, le=0.01, doc="Delta_SCP (variant B: small)")


class PBcB(BackboneConformation):
    """Section 2.2.4, variant B."""

    description = "P+BC(B): whole-body conformation by the backbone method (Fig. 5), Delta_SCP = 0.035 mm"
    Params = PBcBParams
