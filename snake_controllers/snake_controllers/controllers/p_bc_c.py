"""Controller P+BC(C): the backbone method with Delta_SCP = 0.3 mm, a large degree of conformation."""

from __future__ import annotations

from dataclasses import dataclass

from snake_controllers.controllers.p_bc import BackboneConformation, PBcParams
from snake_core.config import spec


@dataclass(frozen=True)
class PBcCParams(PBcParams):
    delta_scp: float = spec(0.3e-3, unit="m", ge=0.0, le=0.01, doc="Delta_SCP (variant C: large)")


class PBcC(BackboneConformation):
    """Section 2.2.4, variant C."""

    description = "P+BC(C): whole-body conformation by the backbone method (Fig. 5), Delta_SCP = 0.3 mm"
    Params = PBcCParams
