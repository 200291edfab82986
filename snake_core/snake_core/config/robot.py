"""The robot's geometry and masses: links, joints, wheels, active wheel and IMU mount."""

from __future__ import annotations

import math
from dataclasses import dataclass

from snake_core.config._load import spec

N_LINKS = 11  # link 0 is the head, link 10 the active-wheel module
N_PITCH = 10  # pitch joint j joins link j-1 (anterior) and link j (posterior)
N_WHEELS = 10  # passive wheel k sits at the anterior end of link k-1


@dataclass(frozen=True)
class Links:
    """Links 0 (head) to 10 (active-wheel module), numbered from the head."""

    length: tuple[float, ...] = spec(
        unit="m",
        gt=0.0,
        le=0.5,
        length=N_LINKS,
        doc="link k: from its anterior end (wheel k+1 axle; the head wheel for link 0) to joint k+1; "
        "link 10: from joint 10 to the active wheel axle",
    )
    mass: tuple[float, ...] = spec(
        unit="kg", gt=0.0, le=2.0, length=N_LINKS, doc="mass of each link with its motors and wheels"
    )
    height: float = spec(0.05, unit="m", gt=0.0, le=0.2, doc="body height, for collision shapes")
    width: float = spec(0.06, unit="m", gt=0.0, le=0.3, doc="body width between the wheel pairs")


@dataclass(frozen=True)
class Wheels:
    """The ten passive wheel pairs, each pair counted as one wheel."""

    diameter: float = spec(0.087, unit="m", gt=0.0, le=0.3)
    friction: float = spec(0.14, ge=0.0, le=2.0, doc="fore-aft friction coefficient against the rubber sheet (S1.3)")
    arm_travel: float = spec(
        0.003, unit="m", ge=0.0, le=0.02, doc="how far a wheel drops on its arm when unloaded (S1.4)"
    )

    @property
    def radius(self) -> float:
        return self.diameter / 2.0


@dataclass(frozen=True)
class ActiveWheel:
    """The tail wheel used only to climb to the start position (S1.2, S2.2)."""

    diameter: float = spec(0.087, unit="m", gt=0.0, le=0.3)
    spin_speed: float = spec(0.72, unit="rad/s", ge=0.0, le=10.0)
    push_angle: float = spec(
        math.radians(-20.0), unit="rad", ge=-math.pi / 2, le=0.0, doc="joint 10 angle pressing the wheel down"
    )
    lift_angle: float = spec(
        math.radians(75.0), unit="rad", ge=0.0, le=math.pi / 2, doc="joint 10 angle lifting the wheel clear"
    )


@dataclass(frozen=True)
class ImuMount:
    """The BNO055 on the last pitch motor (Fig. S1)."""

    link: int = spec(10, ge=0, le=N_LINKS - 1, doc="link the IMU is fixed to")
    offset: float = spec(math.radians(15.0), unit="rad", ge=-math.pi, le=math.pi, doc="phi_offset of S1.2")


@dataclass(frozen=True)
class JointLimits:
    """Position limits of the pitch joints 1..10 (commands are clamped to these)."""

    lower: tuple[float, ...] = spec(unit="rad", ge=-math.pi, le=math.pi, length=N_PITCH)
    upper: tuple[float, ...] = spec(unit="rad", ge=-math.pi, le=math.pi, length=N_PITCH)

    def check(self) -> list[tuple[str, str, str]]:
        return [
            (f"lower[{i}]", f"{lo:g} >= upper {hi:g}", "lower < upper")
            for i, (lo, hi) in enumerate(zip(self.lower, self.upper, strict=True))
            if lo >= hi
        ]


@dataclass(frozen=True)
class RobotConfig:
    """The robot: one description that the model, the twin, the controllers and the analysis share."""

    name: str = spec("vertical-bending snake robot")
    links: Links = spec()
    wheels: Wheels = spec(Wheels())
    active_wheel: ActiveWheel = spec(ActiveWheel())
    imu: ImuMount = spec(ImuMount())
    joint_limits: JointLimits = spec()
    controlled_joints: int = spec(
        9, ge=1, le=N_PITCH, doc="pitch joints 1..n under vertical bending control; joint 10 lifts the active wheel"
    )

    @property
    def n_links(self) -> int:
        return N_LINKS

    @property
    def n_pitch(self) -> int:
        return N_PITCH

    @property
    def n_wheels(self) -> int:
        return N_WHEELS

    @property
    def total_mass(self) -> float:
        return float(sum(self.links.mass))

    @property
    def pitch_names(self) -> tuple[str, ...]:
        return tuple(f"pitch_{j}" for j in range(1, N_PITCH + 1))

    @property
    def wheel_names(self) -> tuple[str, ...]:
        return tuple(f"wheel_{k}" for k in range(1, N_WHEELS + 1))
