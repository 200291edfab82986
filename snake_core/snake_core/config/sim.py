"""The physics twin: numbers the paper does not give, each chosen and explained in docs/twin.md."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from snake_core.config._load import spec


@dataclass(frozen=True)
class ServoModel:
    """The XM430-W350 as the twin emulates it (ROBOTIS e-manual figures, interpolated to the supply voltage)."""

    stall_torque: float = spec(
        4.6, unit="N*m", gt=0.0, le=20.0, doc="at 14 V: between 4.1 N*m at 12 V and 4.8 N*m at 14.8 V (e-manual)"
    )
    no_load_speed: float = spec(
        54.0 * 2.0 * math.pi / 60.0, unit="rad/s", gt=0.0, le=100.0, doc="at 14 V: between 46 and 57 rev/min"
    )
    pwm_limit: int = spec(885, gt=0, doc="PWM Limit (addr 36) default; the position PID output saturates here")
    encoder_ticks: int = spec(4096, gt=0, doc="Present Position (addr 132) resolution per revolution")
    current_step: float = spec(0.00269, unit="A", gt=0.0, doc="Present Current (addr 126) unit")
    velocity_step: float = spec(0.229 * 2.0 * math.pi / 60.0, unit="rad/s", gt=0.0, doc="Present Velocity unit")
    armature: float = spec(0.005, unit=None, ge=0.0, le=1.0, doc="kg*m^2 rotor inertia reflected through the gears")
    damping: float = spec(
        0.05, ge=0.0, le=10.0, doc="N*m*s/rad viscous gear-train loss at the output, also with torque off"
    )
    friction: float = spec(
        0.03, unit="N*m", ge=0.0, le=2.0, doc="Coulomb gear-train friction at the output, also with torque off"
    )
    overload_fraction: float = spec(
        884.0 / 885.0,
        gt=0.0,
        le=1.0,
        doc="drive at or above this fraction of its limit counts as overloaded (884/885: PWM Limit addr 36)",
    )
    overload_time: float = spec(
        3.0, unit="s", gt=0.0, le=60.0, doc="drive held at its limit this long trips Overload (addr 70 bit 5)"
    )
    temperature: float = spec(30.0, ge=-20.0, le=100.0, doc="degC reported as Present Temperature")
    active_wheel_torque: float = spec(
        2.9, unit="N*m", gt=0.0, le=20.0, doc="XM430-W210 stall torque at 14 V: 2.5 at 12 V, 3.0 at 14.8 V (e-manual)"
    )
    active_wheel_gain: float = spec(
        2.0, gt=0.0, le=100.0, doc="N*m*s/rad of the active wheel's velocity loop: full torque at 1.45 rad/s short"
    )
    active_wheel_armature: float = spec(
        0.003, ge=0.0, le=1.0, doc="kg*m^2 rotor inertia of the W210 reflected through its 212.6:1 gears"
    )


@dataclass(frozen=True)
class ContactModel:
    """How MuJoCo resolves wheel-terrain contact."""

    solref_timeconst: float = spec(0.01, unit="s", gt=0.0, le=1.0, doc="contact stiffness time constant")
    solref_dampratio: float = spec(1.0, gt=0.0, le=10.0)
    solimp: tuple[float, ...] = spec([0.95, 0.99, 0.001], length=3, ge=0.0, doc="MuJoCo solimp d0, dwidth, width")
    margin: float = spec(0.0, unit="m", ge=0.0, le=0.01)
    cone: Literal["pyramidal", "elliptic"] = spec("elliptic", doc="MuJoCo friction cone")
    impratio: float = spec(3.0, ge=1.0, le=100.0, doc="friction-to-normal impedance ratio")
    noslip_iterations: int = spec(0, ge=0, le=100, doc="MuJoCo noslip post-processing iterations (0: none)")
    tail_wheel: bool = spec(True, doc="a passive wheel pair without FSR at joint 10, as on every link end (2.1)")
    active_wheel_friction: float = spec(
        1.0, ge=0.0, le=5.0, doc="rubber tyre on the rubber sheet; the paper gives none (docs/twin.md)"
    )


@dataclass(frozen=True)
class Placement:
    """Where the start sequence puts the robot before it settles (S2.2)."""

    wheel8_x: float = spec(0.02, unit="m", ge=-0.5, le=0.5, doc="x of wheel 8's centre on the main bump's rear slope")
    jitter: float = spec(0.002, unit="m", ge=0.0, le=0.05, doc="seeded uniform jitter of that x")
    drop: float = spec(0.001, unit="m", ge=0.0, le=0.05, doc="start this far above the terrain")
    behind_bump_gap: float = spec(
        0.06, unit="m", gt=0.0, le=0.5, doc="'behind_bump': the head wheel's centre this far behind x = 0 (S2.2)"
    )


@dataclass(frozen=True)
class TimingModel:
    """When readings reach the host and commands reach the servos (docs/twin.md, "Timing")."""

    bus_read: float = spec(
        0.004, unit="s", ge=0.0, le=0.03, doc="Fast Sync Read: servos sample to the bus node's stamp"
    )
    bus_write: float = spec(
        0.001, unit="s", ge=0.0, le=0.03, doc="Sync Write after the read; goals act and states publish after it"
    )
    bridge_latency: float = spec(
        0.020, unit="s", ge=0.0, le=0.1, doc="FSR/IMU sample to the bridge's stamp: ADC sweep and serial line"
    )
    ros_hop: float = spec(
        0.001, unit="s", ge=0.0, le=0.05, doc="one DDS hop, publisher to subscriber callback (simulated in process)"
    )
    ros_hop_jitter: float = spec(
        0.0005, unit="s", ge=0.0, le=0.05, doc="mean of the exponential tail added to each simulated hop"
    )


@dataclass(frozen=True)
class FsrModel:
    """The FSR-400 as a sensor (Interlink FSR 400 series data sheet)."""

    threshold: float = spec(
        0.2, unit="N", ge=0.0, le=5.0, doc="actuation force: below it one FSR is an open circuit and reads 0"
    )


@dataclass(frozen=True)
class NoiseModel:
    """Seeded sensor noise."""

    fsr_voltage: float = spec(0.001, unit="V", ge=0.0, le=0.1, doc="s.d. of the FSR divider voltage")
    fsr_voltage_step: float = spec(0.001, unit="V", ge=0.0, le=0.1, doc="ADC step of the voltages (0: none)")
    imu_pitch: float = spec(math.radians(0.1), unit="rad", ge=0.0, le=0.1, doc="s.d. of the IMU pitch")


@dataclass(frozen=True)
class SimConfig:
    """MuJoCo model and servo-emulation settings of the mock hardware."""

    timestep: float = spec(
        0.002, unit="s", gt=0.0, le=0.01, doc='physics step (docs/twin.md, "Step"); divides the control period'
    )
    solver_iterations: int = spec(30, ge=1, le=1000)
    seed: int = spec(0, ge=0)
    tracking_rate: float = spec(60.0, unit="Hz", gt=0.0, doc="ground-truth wheel tracking rate (S2.4 cameras)")
    lockstep_timeout: float = spec(1.0, unit="s", gt=0.0, le=60.0, doc="wall time to wait for the controller")
    startup_timeout: float = spec(20.0, unit="s", gt=0.0, le=600.0, doc="wall time to wait for a first controller")
    servo: ServoModel = spec(ServoModel())
    contact: ContactModel = spec(ContactModel())
    placement: Placement = spec(Placement())
    timing: TimingModel = spec(TimingModel())
    fsr: FsrModel = spec(FsrModel())
    noise: NoiseModel = spec(NoiseModel())
    vary: dict[str, str] = spec(
        {},
        doc="documented 'LO:HI' range of a dotted config key for `--vary KEY` (docs/sweeps.md); each cites its source",
    )

    def check(self) -> list[tuple[str, str, str]]:
        s = self.contact.solref_timeconst
        if s < 2.0 * self.timestep:
            return [("contact.solref_timeconst", f"{s:g} s", f">= 2 timesteps ({2 * self.timestep:g} s) for stability")]
        return []
