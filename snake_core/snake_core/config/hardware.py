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
    pitch_zero: tuple[int, ...] = spec(
        [2048] * N_PITCH, ge=0, le=4095, length=N_PITCH, doc="Present Position ticks (addr 132) at theta_j = 0"
    )
    pitch_direction: tuple[int, ...] = spec(
        [1] * N_PITCH, ge=-1, le=1, length=N_PITCH, doc="+1 when ticks grow with theta_j, -1 when they fall"
    )
    yaw_zero: tuple[int, ...] = spec([2048] * (N_PITCH - 1), ge=0, le=4095, length=N_PITCH - 1)
    yaw_direction: tuple[int, ...] = spec([1] * (N_PITCH - 1), ge=-1, le=1, length=N_PITCH - 1)
    active_wheel_direction: int = spec(1, ge=-1, le=1, doc="+1 when a positive Goal Velocity drives forward")
    yaw_limit: float = spec(
        0.35, unit="rad", gt=0.0, le=3.14, unit_required=True, doc="yaw goals are clamped to +-this"
    )
    velocity_limit: float = spec(4.0, unit="rad/s", gt=0.0, le=20.0, doc="largest goal velocity (active wheel)")
    min_firmware: int = spec(38, ge=0, le=255, doc="lowest Firmware Version (addr 6) accepted at start")
    fast_sync_read: bool = spec(True, doc="use Fast Sync Read (0x8A) where every servo's firmware has it")
    # 0 would disable the watchdog (addr 98), so a hung host would leave goals acting: refused.
    bus_watchdog: float = spec(
        0.1,
        unit="s",
        ge=0.02,
        le=2.54,
        unit_required=True,
        doc="Bus Watchdog (addr 98, 20 ms steps): servos stop when the host is silent",
    )
    latency_timer: float = spec(
        0.001, unit="s", ge=0.001, le=0.016, unit_required=True, doc="USB-serial latency timer to request"
    )
    retry_budget: float = spec(
        0.012, unit="s", ge=0.0, le=0.5, doc="time one cycle may spend retrying a failed read before giving up"
    )
    lost_after: float = spec(0.5, unit="s", gt=0.0, le=10.0, doc="no servo answering this long: the bus is lost")
    silent_after: float = spec(
        0.25,
        unit="s",
        ge=0.05,
        le=5.0,
        doc="one servo not answering this long (and 3 cycles): it is silent, an ERROR that ends the trial",
    )
    reopen_period: float = spec(0.5, unit="s", gt=0.0, le=10.0, doc="how often a lost port is reopened")
    housekeeping_period: float = spec(
        1.0, unit="s", gt=0.0, le=60.0, doc="how often temperature (addr 146) and voltage (addr 144) are read"
    )
    torque_on_start: bool = spec(True, doc="enable torque once goals equal present positions")
    command_timeout: float = spec(
        0.1,
        unit="s",
        ge=0.02,
        le=1.0,
        doc="a goal is held this long after its command; past it the joint holds its present angle",
    )

    def check(self) -> list[tuple[str, str, str]]:
        ids = [*self.pitch_ids, *self.yaw_ids, self.active_wheel_id]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        found = [("pitch_ids", f"duplicate IDs {dup}", "every servo a distinct ID")] if dup else []
        for key in ("pitch_direction", "yaw_direction"):
            values: tuple[int, ...] = getattr(self, key)
            if 0 in values:
                found.append((key, f"0 at index {values.index(0)}", "+1 or -1"))
        if self.active_wheel_direction == 0:
            found.append(("active_wheel_direction", "0", "+1 or -1"))
        return found


@dataclass(frozen=True)
class NetworkConfig:
    """The robot's ROS graph: a domain of its own and discovery kept to this host or named peers."""

    domain_id: int = spec(57, ge=0, le=101, doc="ROS_DOMAIN_ID of the robot path (0 is everyone's default)")
    discovery: Literal["localhost", "subnet", "peers"] = spec(
        "localhost", doc="ROS_AUTOMATIC_DISCOVERY_RANGE: this host only, the subnet, or this host plus `peers`"
    )
    peers: tuple[str, ...] = spec((), doc="hosts for ROS_STATIC_PEERS when discovery is 'peers'")

    def check(self) -> list[tuple[str, str, str]]:
        if self.discovery == "peers" and not self.peers:
            return [("peers", "an empty list", "at least one host when discovery is 'peers'")]
        return []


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
    late_after: float = spec(
        0.1, unit="s", gt=0.0, le=5.0, doc="a line arriving this much later than its board time implies is late"
    )
    stale_after: float = spec(0.5, unit="s", gt=0.0, le=10.0, doc="no valid line this long: the board is silent")
    reopen_period: float = spec(0.5, unit="s", gt=0.0, le=10.0, doc="how often a lost port is reopened")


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

    @property
    def fits(self) -> list[tuple[float, float]]:
        """(k, b) of each FSR in order, as the board emulators and the firmware tables take them."""
        return [(s.k, s.b) for s in self.sensors]
