"""What the robot senses at a control tick, each signal with the time it was sampled (Section 2.1)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from snake_core.config.hardware import MotorsConfig
from snake_core.config.robot import N_LINKS, N_PITCH, N_WHEELS, RobotConfig
from snake_core.kinematics import link_pitches_from_imu
from snake_core.signals import ContactReadings, ImuReading, LinkPitchEstimate, MotorReadings

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

MOTORS = "motors"
CONTACT = "contact"
IMU = "imu"
SENSORS = (MOTORS, CONTACT, IMU)

NEVER = -math.inf  # the stamp of a signal not yet received: its age is infinite


@dataclass(frozen=True)
class Observation:
    """Sensed state at time ``t``; arrays are indexed from the head (index 0 = joint 1 / wheel 1 / link 0).

    Motor data arrive at 31 Hz and FSR/IMU data at 23 Hz while control runs at 100 Hz, so every
    group carries its own sample stamp and the consumer decides how old is too old.
    """

    t: float
    theta: FloatArray  # rad, pitch joints 1..10
    current: FloatArray  # A, pitch joints 1..10
    torque: FloatArray  # N*m, k_tau * current (Section 2.2.3)
    force: FloatArray  # N, wheels 1..10 (left + right FSR)
    imu_pitch: float  # rad, phi_IMU
    link_pitch: FloatArray  # rad, links 0..10 by S1.2
    motor_stamp: float = NEVER
    contact_stamp: float = NEVER
    imu_stamp: float = NEVER

    def age(self, sensor: str) -> float:
        """Seconds since ``sensor`` (MOTORS, CONTACT or IMU) was sampled; inf when never."""
        stamp = {MOTORS: self.motor_stamp, CONTACT: self.contact_stamp, IMU: self.imu_stamp}[sensor]
        return self.t - stamp

    def contact(self, threshold: float = 0.0) -> BoolArray:
        """Wheels 1..10 touching the terrain, the FSR used as an on-off switch (Section 2.2.4)."""
        touching: BoolArray = self.force > threshold
        return touching

    @classmethod
    def make(
        cls,
        t: float,
        theta: FloatArray | list[float],
        *,
        current: FloatArray | list[float] | None = None,
        force: FloatArray | list[float] | None = None,
        imu_pitch: float = math.nan,
        torque_constant: float = 1.78,
        imu_offset: float = math.radians(15.0),
        stamps: float | None = None,
    ) -> Observation:
        """An observation from plain arrays, every group sampled at ``stamps`` (default ``t``): for tests and tools."""
        th = np.asarray(theta, dtype=float)
        cur = np.zeros(N_PITCH) if current is None else np.asarray(current, dtype=float)
        f = np.zeros(N_WHEELS) if force is None else np.asarray(force, dtype=float)
        stamp = t if stamps is None else stamps
        pitch = link_pitches_from_imu(imu_pitch, th, imu_offset) if math.isfinite(imu_pitch) else _nan(N_LINKS)
        return cls(
            t=t,
            theta=th,
            current=cur,
            torque=torque_constant * cur,
            force=f,
            imu_pitch=imu_pitch,
            link_pitch=pitch,
            motor_stamp=stamp,
            contact_stamp=stamp,
            imu_stamp=stamp if math.isfinite(imu_pitch) else NEVER,
        )


def _nan(n: int) -> FloatArray:
    return np.full(n, math.nan)


class ObservationBuilder:
    """Keeps the newest reading of each sensor and assembles the Observation at any control time.

    The trial runner feeds it the twin's records; the controller node feeds it converted messages.
    """

    def __init__(self, robot: RobotConfig, motors: MotorsConfig) -> None:
        self._names = robot.pitch_names
        self._k_tau = motors.torque_constant
        self._imu_offset = robot.imu.offset
        self._theta = _nan(N_PITCH)
        self._current = _nan(N_PITCH)
        self._force = _nan(N_WHEELS)
        self._imu_pitch = math.nan
        self.motor_stamp = NEVER
        self.contact_stamp = NEVER
        self.imu_stamp = NEVER

    @property
    def has_motors(self) -> bool:
        """Every pitch joint has reported an angle at least once."""
        return bool(np.all(np.isfinite(self._theta)))

    def add_motors(self, r: MotorReadings) -> None:
        """Take the pitch joints' angles and currents; a servo marked invalid keeps its previous values.

        The motor stamp moves only when every pitch joint read valid: frozen angles of a silent servo are
        stale data, and the node holds once they are older than ``stale_after`` (docs/safety.md).
        """
        lookup = {n: i for i, n in enumerate(r.name)}
        complete = True
        for j, name in enumerate(self._names):
            i = lookup.get(name)
            if i is None or not bool(r.valid[i]):
                complete = False
                continue
            self._theta[j] = float(r.position[i])
            self._current[j] = float(r.current[i])
        if complete:
            self.motor_stamp = max(self.motor_stamp, r.stamp)

    def add_contact(self, c: ContactReadings) -> None:
        n = min(N_WHEELS, c.force.size)
        # a NaN force would poison Eq. 3 and 5; the bridge clamps to [0, 20] N, so treat NaN as no reading
        fresh = np.asarray(c.force[:n], dtype=float)
        keep = np.isfinite(fresh)
        window = self._force[:n]
        window[keep] = fresh[keep]
        window[np.isnan(window)] = 0.0  # a wheel whose first reading is NaN counts as unloaded
        self.contact_stamp = max(self.contact_stamp, c.stamp)

    def add_imu(self, i: ImuReading) -> None:
        if math.isfinite(i.pitch):
            self._imu_pitch = float(i.pitch)
            self.imu_stamp = max(self.imu_stamp, i.stamp)

    def add_link_pitches(self, p: LinkPitchEstimate) -> None:
        """A bridge-side S1.2 estimate; used only for phi_IMU when no /imu sample is newer."""
        if math.isfinite(p.imu_pitch) and p.stamp > self.imu_stamp:
            self._imu_pitch = float(p.imu_pitch)
            self.imu_stamp = p.stamp

    def observation(self, t: float) -> Observation:
        """The newest of everything at control time ``t``; link pitches by S1.2 from phi_IMU and the newest angles."""
        theta = self._theta.copy()
        current = self._current.copy()
        if math.isfinite(self._imu_pitch) and self.has_motors:
            pitch = link_pitches_from_imu(self._imu_pitch, theta, self._imu_offset)
        else:
            pitch = _nan(N_LINKS)
        return Observation(
            t=t,
            theta=theta,
            current=current,
            torque=self._k_tau * current,
            force=self._force.copy(),
            imu_pitch=self._imu_pitch,
            link_pitch=pitch,
            motor_stamp=self.motor_stamp,
            contact_stamp=self.contact_stamp,
            imu_stamp=self.imu_stamp,
        )
