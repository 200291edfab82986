"""The controller host: rate, staleness limit, and each controller's parameters (validated by its plugin)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from snake_core.config._load import spec


@dataclass(frozen=True)
class ControllersConfig:
    """Parameters of the controller node; ``params`` maps a registered controller name to its gains."""

    rate: float = spec(100.0, unit="Hz", gt=0.0, le=1000.0, doc="control rate (Section 2.2)")
    stale_after: float = spec(0.25, unit="s", gt=0.0, le=10.0, doc="hold the last goals when sensor data are older")
    default: str = spec("P+HC", doc="controller used when none is named")
    params: dict[str, dict[str, Any]] = spec({}, doc="controller name -> its parameters")
