"""The end rules of a trial (S2.3) and the start sequence (S2.2)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from snake_core.config._load import spec


@dataclass(frozen=True)
class TrialConfig:
    """When a trial ends and how it starts."""

    max_duration: float = spec(180.0, unit="s", gt=0.0, le=3600.0, doc="a trial that reaches this ends as a failure")
    stuck_time: float = spec(15.0, unit="s", gt=0.0, doc="no forward progress for this long (S2.3)")
    stuck_distance: float = spec(
        0.005, unit="m", gt=0.0, le=1.0, unit_required=True, doc="progress smaller than this counts as none"
    )
    periodic_cycles: int = spec(2, ge=0, doc="cycles of periodic motion required before 'stuck' ends a trial")
    stall_wait: float = spec(10.0, unit="s", gt=0.0, doc="no progress for this long after a motor stall ends the trial")
    settle_time: float = spec(3.0, unit="s", gt=0.0, le=60.0, doc="torques off while the body settles onto the terrain")
    safe_state: Literal["hold", "off"] = spec(
        "hold", doc="motors at the end of a trial: hold the last goals, or torque off"
    )
    liveness_timeout: float = spec(2.0, unit="s", gt=0.0, le=60.0, doc="a node silent this long aborts the trial")
    status_rate: float = spec(10.0, unit="Hz", gt=0.0, le=100.0, doc="rate of /trial_status and of the rule checks")
    climb_pitch: float = spec(
        math.radians(30.0),
        unit="rad",
        gt=0.0,
        le=math.pi / 2,
        unit_required=True,
        doc="S2.2: the joint at the bump pitches up this far",
    )
    climb_contact_force: float = spec(
        0.3, unit="N", gt=0.0, le=20.0, doc="S2.2: a wheel pushing the bump harder than this triggers propagation"
    )
    climb_last_wheel: int = spec(
        8, ge=2, le=10, doc="S2.2: the climb ends when this wheel (third from the tail) touches the bump"
    )
    climb_timeout: float = spec(300.0, unit="s", gt=0.0, doc="the climb is abandoned after this long")
    # chosen: the twin's climbs propagate every 1.4-6.6 s (cases i, ii, iv, seed 0); 30 s is five such gaps
    climb_stall_time: float = spec(
        30.0, unit="s", ge=5.0, le=300.0, doc="S2.2: no propagation this long ends the climb"
    )
