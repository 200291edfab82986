"""The bridge's ROS-free core: S1.4-S1.5 forces, phi_IMU and S1.2 link pitches, and the line statistics."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from snake_core.config.hardware import FsrCalibration, SensorsConfig
from snake_core.fsr import wheel_forces_from_voltages
from snake_core.kinematics import imu_pitch_from_quaternion, link_pitches_from_imu
from snake_core.signals import ContactReadings, ImuReading, LinkPitchEstimate
from snake_hw.bridge.protocol import (
    N_FSR,
    ST_ADS_SHIFT,
    ST_IMU_ABSENT,
    ST_IMU_LOST,
    ST_IMU_NODATA,
    LineError,
    Reply,
    Sample,
    format_command,
    parse_message,
)

# A divider from V_ref through the FSR to R_M can only reach V_ref with a shorted sensor: at 20 N
# (max_force) the S1.4 fits give R ~ 0.4 kohm, V ~ 0.96 V_ref. A channel at or above 0.99 V_ref
# (R < 0.01 R_M) for STUCK_AFTER of board time is stuck at the rail (chosen, range 0.97..0.995).
RAIL_FRACTION = 0.99
MIN_RATE, MAX_RATE = 1, 50  # Hz the firmware's RATE command takes (a 215-byte line is 18.7 ms at 115200)
STUCK_AFTER = 0.5  # s of board time (chosen: ~12 lines at 23 Hz, above any impact transient)


class BridgeError(Exception):
    """The bridge was given data it cannot use (wrong number of joint angles)."""


@dataclass
class LineStats:
    """What /diagnostics reports about the serial stream."""

    good: int = 0
    corrupt: int = 0
    dropped: int = 0  # sequence numbers that never arrived
    late: int = 0
    reopens: int = 0
    replies: int = 0  # $ACK/$ERR/$INF lines
    last_error: str = ""
    last_reply: str = ""


@dataclass(frozen=True)
class Fault:
    """A sensor fault the board's lines show; ``code`` is a contract-1 fault code (docs/safety.md)."""

    code: str
    message: str


@dataclass(frozen=True)
class SensorHealth:
    """What the sensors' /diagnostics status says: level "ok", "warn" or "error", and the faults behind it."""

    level: str
    message: str
    faults: tuple[Fault, ...] = ()


def _join(channels: Sequence[int]) -> str:
    return ",".join(str(c) for c in channels)


class BridgeCore:
    """Turns board lines into contact forces, an IMU reading and link pitches (docs/conventions.md)."""

    def __init__(self, sensors: SensorsConfig, calibration: FsrCalibration, imu_offset: float) -> None:
        self.sensors = sensors
        self.fits = [(s.k, s.b) for s in calibration.sensors]
        self.imu_offset = imu_offset
        self.stats = LineStats()
        self.last_sequence: int | None = None
        self.last_board_time = 0.0
        self.min_offset = math.inf  # smallest (arrival - board time) seen: the transport delay without queueing
        self.status = 0  # the latest line's status word
        self.info: dict[str, str] = {}  # the board's latest $INF banner
        self.rail_since: list[float | None] = [None] * N_FSR  # board time each channel reached the rail

    def greeting(self) -> bytes:
        """What the bridge sends the board on every open and boot: ``$RATE,<sensors.rate>`` (firmware/ takes
        whole 1..50 Hz) and ``$INFO`` (its banner, kept in /diagnostics); boards without commands ignore it."""
        rate = self.sensors.rate
        if rate == round(rate) and MIN_RATE <= rate <= MAX_RATE:
            return format_command("RATE", round(rate)) + format_command("INFO")
        return format_command("INFO")

    def line(self, raw: bytes, arrival: float) -> tuple[ContactReadings, ImuReading | None] | None:
        """One raw line; None when it is corrupt (counted) or a reply to a command (kept)."""
        try:
            message = parse_message(raw)
        except LineError as exc:
            self.stats.corrupt += 1
            self.stats.last_error = str(exc)
            return None
        if isinstance(message, Reply):
            self.stats.replies += 1
            self.stats.last_reply = ",".join((message.tag, *message.fields))
            if message.tag == "INF":
                self.info = message.info()
            return None
        self._count(message, arrival)
        self._watch(message)
        return self.convert(message, arrival)

    def _watch(self, sample: Sample) -> None:
        self.status = sample.status
        rail = RAIL_FRACTION * self.sensors.fsr.v_ref
        for k, v in enumerate(sample.voltages):
            if v < rail:
                self.rail_since[k] = None
            elif self.rail_since[k] is None:
                self.rail_since[k] = sample.board_time

    def stuck_channels(self) -> list[int]:
        """FSRs (1..20) held at the rail for STUCK_AFTER of board time, up to the latest line."""
        now = self.last_board_time
        return [k + 1 for k, t in enumerate(self.rail_since) if t is not None and now - t >= STUCK_AFTER]

    def health(self) -> SensorHealth:
        """The sensors' state from the latest lines: IMU faults, silent ADCs, channels stuck at the rail."""
        faults: list[Fault] = []
        if self.status & ST_IMU_ABSENT:
            faults.append(Fault("imu_absent", "no BNO055 on the board's I2C bus since it started (chip id 0xA0)"))
        elif self.status & ST_IMU_LOST:
            faults.append(Fault("imu_lost", "the BNO055 stopped answering or left its fusion mode"))
        silent = [c for c in range(1, 5) if self.status >> (ST_ADS_SHIFT + c - 1) & 1]
        if silent:
            fsrs = [4 * (c - 1) + i for c in silent for i in range(1, 5)]
            chips = ", ".join(f"U{c}" for c in silent)
            faults.append(Fault(f"adc_absent:{_join(fsrs)}", f"ADS1015 {chips} silent: FSR {_join(fsrs)} unread"))
        stuck = self.stuck_channels()
        if stuck:
            rail = RAIL_FRACTION * self.sensors.fsr.v_ref
            faults.append(
                Fault(
                    f"adc_stuck:{_join(stuck)}", f"FSR {_join(stuck)} at the rail (>= {rail:.2f} V) for {STUCK_AFTER} s"
                )
            )
        if faults:
            return SensorHealth("error", "; ".join(f.message for f in faults), tuple(faults))
        if self.status & ST_IMU_NODATA:
            return SensorHealth("warn", "IMU starting: no orientation yet")
        return SensorHealth("ok", "ok")

    def _count(self, sample: Sample, arrival: float) -> None:
        self.stats.good += 1
        if self.last_sequence is not None:
            gap = (sample.sequence - self.last_sequence - 1) & 0xFFFFFFFF
            if gap < 1_000_000:  # a board reset restarts at 0: not a loss of four billion lines
                self.stats.dropped += gap
        self.last_sequence = sample.sequence
        self.last_board_time = sample.board_time
        offset = arrival - sample.board_time
        if offset < self.min_offset:
            self.min_offset = offset
        elif offset - self.min_offset > self.sensors.late_after:
            self.stats.late += 1

    def reset_stream(self) -> None:
        """After a reopen the board may have restarted: forget sequence, clock offset and rail times."""
        self.last_sequence = None
        self.min_offset = math.inf
        self.rail_since = [None] * N_FSR

    def convert(self, sample: Sample, stamp: float) -> tuple[ContactReadings, ImuReading | None]:
        fsr = self.sensors.fsr
        left, right = wheel_forces_from_voltages(sample.voltages, self.fits, fsr.v_ref, fsr.r_m, fsr.max_force)
        fl, fr = np.array(left), np.array(right)
        force = fl + fr
        v = np.array(sample.voltages, dtype=float)
        contact = ContactReadings(
            stamp=stamp,
            sequence=sample.sequence,
            board_time=sample.board_time,
            force=force,
            force_left=fl,
            force_right=fr,
            voltage_left=v[0::2].copy(),
            voltage_right=v[1::2].copy(),
            contact=force > 0.0,
        )
        if sample.quaternion is None:
            return contact, None  # the status word says why (health())
        w, x, y, z = sample.quaternion
        imu = ImuReading(stamp=stamp, orientation=(w, x, y, z), pitch=imu_pitch_from_quaternion(w, x, y, z))
        return contact, imu

    def link_pitches(self, imu: ImuReading, theta: Sequence[float]) -> LinkPitchEstimate:
        """S1.2 with theta_1..theta_10 from the latest /motor_states."""
        if len(theta) != 10:
            raise BridgeError(f"{len(theta)} joint angles, S1.2 needs theta_1..theta_10")
        pitch = link_pitches_from_imu(imu.pitch, list(theta), self.imu_offset)
        return LinkPitchEstimate(stamp=imu.stamp, imu_pitch=imu.pitch, pitch=pitch)
