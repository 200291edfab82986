"""The hardware: the Dynamixel bus, the Arduino FSR/IMU board and the FSR calibration."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from snake_core.config._load import spec
from snake_core.config.robot import N_PITCH, N_WHEELS


@dataclass(frozen=True)
class MotorsConfig:
    """One RS485 bus through a U2D2: 10 pitch servos, 9 yaw servos, the active-wheel servo."""

    port: str = spec("/dev/ttyUSB0", doc="serial device of the U2D2")
    baud: int = spec(1_000_000, gt=0, doc="bus baud rate, as set on every servo (addr 8)")
    pitch_ids: tuple[int, ...] = spec(
        unit=None, ge=0, le=252, length=N_PITCH, doc="IDs of pitch joints 1..10 from the head"
    )
    yaw_ids: tuple[int, ...] = spec(ge=0, le=252, length=N_PITCH - 1, doc="IDs of the yaw joints, held straight")
    active_wheel_id: int = spec(ge=0, le=252)
    pitch_model: int = spec(1020, ge=0, doc="model number expected at pitch and yaw IDs (XM430-W350: 1020)")
    active_wheel_model: int = spec(1030, ge=0, doc="model number expected at the active-wheel ID (XM430-W210: 1030)")
    torque_constant: float = spec(1.78, unit="N*m/A", gt=0.0, le=10.0, doc="k_tau: torque per unit current")
    supply_voltage: float = spec(14.0, unit="V", gt=0.0, le=16.0)
    current_limit: float = spec(3.2, unit="A", gt=0.0, le=3.3, doc="largest goal current magnitude sent")
    rate: float = spec(31.0, unit="Hz", gt=0.0, le=500.0, doc="bus cycle rate")
    shutdown_torque: Literal["hold", "off"] = spec("hold", doc="what the servos do when the bus node stops")
    position_p_gain: int = spec(800, ge=0, le=16383, doc="Position P Gain (addr 84), XM430 default")
    position_i_gain: int = spec(0, ge=0, le=16383, doc="Position I Gain (addr 82)")
    position_d_gain: int = spec(0, ge=0, le=16383, doc="Position D Gain (addr 80)")

    def check(self) -> list[tuple[str, str, str]]:
        ids = [*self.pitch_ids, *self.yaw_ids, self.active_wheel_id]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        return [("pitch_ids", f"duplicate IDs {dup}", "every servo a distinct ID")] if dup else []


@dataclass(frozen=True)
class FsrCircuit:
    """The divider of S1.4: FSR in series with R_M, supplied with V_ref."""

    v_ref: float = spec(3.3, unit="V", gt=0.0, le=5.5)
    r_m: float = spec(10_000.0, unit="ohm", gt=0.0)
    max_force: float = spec(20.0, unit="N", gt=0.0, doc="readings above this are set to it (S1.4)")


@dataclass(frozen=True)
class SensorsConfig:
    """The Arduino Mega collecting the 20 FSR voltages and the IMU."""

    port: str = spec("/dev/ttyACM0")
    baud: int = spec(115200, gt=0)
    rate: float = spec(23.0, unit="Hz", gt=0.0, le=1000.0)
    fsr: FsrCircuit = spec(FsrCircuit())


@dataclass(frozen=True)
class FsrSensorFit:
    """One FSR's fit of S1.5: ln F = k ln R + ln g + b, F in N and R in ohm."""

    k: float = spec(lt=0.0, ge=-10.0, doc="k_FSR, slope in log-log")
    b: float = spec(ge=-50.0, le=50.0, doc="b_FSR, intercept (natural logarithm)")
    r2: float | None = spec(None, ge=0.0, le=1.0, doc="fit quality when calibrated")


@dataclass(frozen=True)
class FsrCalibration:
    """Per-sensor constants, FSR 2k-1 left and 2k right for wheel k."""

    sensors: tuple[FsrSensorFit, ...] = spec(length=2 * N_WHEELS)
    date: str = spec("", doc="when the calibration was made")
