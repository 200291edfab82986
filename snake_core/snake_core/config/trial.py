"""The end rules of a trial (S2.3) and the start sequence (S2.2)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from snake_core.config._load import spec


@dataclass(frozen=True)
class TrialConfig:
    """When a trial ends and how it starts."""

    max_duration: float = spec(180.0, unit="s", gt=0.0, le=3600.0, doc="a trial that reaches this ends as a failure")
    stuck_time: float = spec(15.0, unit="s", gt=0.0, doc="no forward progress for this long (S2.3)")
    stuck_distance: float = spec(0.005, unit="m", gt=0.0, doc="progress smaller than this counts as none")
    periodic_cycles: int = spec(2, ge=0, doc="cycles of periodic motion required before 'stuck' ends a trial")
    flip_pitch: float = spec(
        math.radians(80.0), unit="rad", gt=0.0, le=math.pi, doc="a link steeper than this risks flipping over"
    )
    self_collision_angle: float = spec(
        math.radians(100.0), unit="rad", gt=0.0, le=math.pi, doc="a joint bent further risks self-collision"
    )
    stall_wait: float = spec(10.0, unit="s", gt=0.0, doc="no progress for this long after a motor stall ends the trial")
    settle_time: float = spec(3.0, unit="s", gt=0.0, le=60.0, doc="torques off while the body settles onto the terrain")
