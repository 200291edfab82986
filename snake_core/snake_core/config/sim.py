"""The physics twin: numbers the paper does not give, each chosen and explained in docs/twin.md."""

from __future__ import annotations

from dataclasses import dataclass

from snake_core.config._load import spec


@dataclass(frozen=True)
class SimConfig:
    """MuJoCo model and servo-emulation settings of the mock hardware."""

    timestep: float = spec(0.001, unit="s", gt=0.0, le=0.01)
    seed: int = spec(0, ge=0)
    tracking_rate: float = spec(60.0, unit="Hz", gt=0.0, doc="ground-truth wheel tracking rate (S2.4 cameras)")
