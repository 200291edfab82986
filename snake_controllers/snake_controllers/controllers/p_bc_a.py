"""Controller P+BC(A): the backbone method with Delta_SCP = 0.1 mm, a medium degree of conformation."""

from __future__ import annotations

from dataclasses import dataclass

from snake_controllers.controllers.p_bc import BackboneConformation, PBcParams
from snake_core.config import spec


@dataclass(frozen=True)
class PBcAParams(PBcParams):
    delta_scp: float = spec(0.1e-3, unit="m", ge=0.0, le=0.01, doc="Delta_SCP (variant A: medium)")


class PBcA(BackboneConformation):
    """Section 2.2.4, variant A."""

    description = "P+BC(A): whole-body conformation by the backbone method (Fig. 5), Delta_SCP = 0.1 mm"
    Params = PBcAParams
