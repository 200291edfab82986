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
from snake_hw.bridge.protocol import LineError, Sample, parse_line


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
    last_error: str = ""


class BridgeCore:
    """Turns board lines into contact forces, an IMU reading and link pitches (docs/conventions.md)."""

    def __init__(self, sensors: SensorsConfig, calibration: FsrCalibration, imu_offset: float) -> None:
        self.sensors = sensors
        self.fits = [(s.k, s.b) for s in calibration.sensors]
        self.imu_offset = imu_offset
        self.stats = LineStats()
        self.last_sequence: int | None = None
        self.min_offset = math.inf  # smallest (arrival - board time) seen: the transport delay without queueing

    def line(self, raw: bytes, arrival: float) -> tuple[ContactReadings, ImuReading] | None:
        """One raw line; None (and counted) when it is corrupt."""
        try:
            sample = parse_line(raw)
        except LineError as exc:
            self.stats.corrupt += 1
            self.stats.last_error = str(exc)
            return None
        self._count(sample, arrival)
        return self.convert(sample, arrival)

    def _count(self, sample: Sample, arrival: float) -> None:
        self.stats.good += 1
        if self.last_sequence is not None:
            gap = (sample.sequence - self.last_sequence - 1) & 0xFFFFFFFF
            if gap < 1_000_000:  # a board reset restarts at 0: not a loss of four billion lines
                self.stats.dropped += gap
        self.last_sequence = sample.sequence
        offset = arrival - sample.board_time
        if offset < self.min_offset:
            self.min_offset = offset
        elif offset - self.min_offset > self.sensors.late_after:
            self.stats.late += 1

    def reset_stream(self) -> None:
        """After a reopen the board may have restarted: forget sequence and clock offset."""
        self.last_sequence = None
        self.min_offset = math.inf

    def convert(self, sample: Sample, stamp: float) -> tuple[ContactReadings, ImuReading]:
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
        w, x, y, z = sample.quaternion
        imu = ImuReading(stamp=stamp, orientation=(w, x, y, z), pitch=imu_pitch_from_quaternion(w, x, y, z))
        return contact, imu

    def link_pitches(self, imu: ImuReading, theta: Sequence[float]) -> LinkPitchEstimate:
        """S1.2 with theta_1..theta_10 from the latest /motor_states."""
        if len(theta) != 10:
            raise BridgeError(f"{len(theta)} joint angles, S1.2 needs theta_1..theta_10")
        pitch = link_pitches_from_imu(imu.pitch, list(theta), self.imu_offset)
        return LinkPitchEstimate(stamp=imu.stamp, imu_pitch=imu.pitch, pitch=pitch)
