"""ROS-free records of what the hardware reports and accepts; nodes convert them to and from snake_msgs.

One hardware interface, two implementations: the Dynamixel bus plus the FSR/IMU bridge, and the
MuJoCo twin, both produce these records, so the controllers, the recorder and the analysis cannot
tell which one ran. Fields mirror the messages of the same name (units and signs there).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
UInt8Array = NDArray[np.uint8]

MODE_CURRENT = 0
MODE_VELOCITY = 1
MODE_POSITION = 3
MODES = (MODE_CURRENT, MODE_VELOCITY, MODE_POSITION)
_MODE_SET = frozenset(MODES)
# The ROS parameter of the controller, supervisor, bus and mock nodes that holds the trial's command token:
# its commanders put it in every MotorCommand's header.frame_id, its hardware node refuses a command
# without it (docs/safety.md, "Whose commands").
TOKEN_PARAM = "command_token"

# Hardware Error Status (addr 70) bits
HW_ERROR_INPUT_VOLTAGE = 1 << 0
HW_ERROR_OVERHEATING = 1 << 2
HW_ERROR_ENCODER = 1 << 3
HW_ERROR_ELECTRICAL_SHOCK = 1 << 4
HW_ERROR_OVERLOAD = 1 << 5


def _floats(n: int, fill: float = 0.0) -> FloatArray:
    return np.full(n, fill, dtype=float)


@dataclass
class MotorReadings:
    """One bus cycle of servo readings (snake_msgs/MotorStates)."""

    stamp: float
    name: tuple[str, ...]
    id: tuple[int, ...]
    valid: BoolArray
    position: FloatArray
    velocity: FloatArray
    current: FloatArray
    effort: FloatArray
    operating_mode: UInt8Array
    torque_enabled: BoolArray
    hardware_error: UInt8Array
    alert: BoolArray
    temperature: FloatArray
    voltage: FloatArray

    @classmethod
    def empty(cls, names: tuple[str, ...], ids: tuple[int, ...], stamp: float = 0.0) -> MotorReadings:
        n = len(names)
        return cls(
            stamp=stamp,
            name=names,
            id=ids,
            valid=np.zeros(n, dtype=bool),
            position=_floats(n),
            velocity=_floats(n),
            current=_floats(n),
            effort=_floats(n),
            operating_mode=np.full(n, MODE_POSITION, dtype=np.uint8),
            torque_enabled=np.zeros(n, dtype=bool),
            hardware_error=np.zeros(n, dtype=np.uint8),
            alert=np.zeros(n, dtype=bool),
            temperature=_floats(n, np.nan),
            voltage=_floats(n, np.nan),
        )

    def index(self, name: str) -> int:
        return self.name.index(name)

    def valid_rows(self, joints: Sequence[str]) -> list[int]:
        """Rows of the named joints that read validly, in ``joints`` order (a silent servo is left out)."""
        index = {n: i for i, n in enumerate(self.name)}
        return [index[n] for n in joints if n in index and bool(self.valid[index[n]])]

    def select(self, names: tuple[str, ...], values: FloatArray) -> FloatArray:
        """``values`` (one of the arrays above) reordered to ``names``."""
        lookup = {n: i for i, n in enumerate(self.name)}
        return np.array([values[lookup[n]] for n in names], dtype=values.dtype)


@dataclass
class ContactReadings:
    """One line of FSR readings, converted (snake_msgs/ContactForces)."""

    stamp: float
    sequence: int
    board_time: float
    force: FloatArray
    force_left: FloatArray
    force_right: FloatArray
    voltage_left: FloatArray
    voltage_right: FloatArray
    contact: BoolArray


@dataclass
class ImuReading:
    """One IMU sample (sensor_msgs/Imu) with the pitch phi_IMU derived from it."""

    stamp: float
    orientation: tuple[float, float, float, float]  # (w, x, y, z), world frame
    pitch: float  # rad, phi_IMU (docs/conventions.md)
    angular_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)  # rad/s
    linear_acceleration: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s^2


@dataclass
class JointCommand:
    """Goals for named joints (snake_msgs/MotorCommand): rad, A or rad/s by mode."""

    stamp: float
    name: tuple[str, ...]
    mode: UInt8Array
    goal: FloatArray

    def check(self) -> None:
        """Raise ValueError naming the joint when a goal is not finite or a mode is unknown."""
        if not (len(self.name) == len(self.mode) == len(self.goal)):
            raise ValueError(
                f"command arrays differ in length: {len(self.name)} names, {len(self.mode)} modes, {len(self.goal)} goals"
            )
        # every tick checks a command: the whole arrays at once, the joint named only when one is bad
        if np.isfinite(self.goal).all() and set(np.asarray(self.mode).tolist()) <= _MODE_SET:
            return
        for n, m, g in zip(self.name, self.mode, self.goal, strict=True):
            if int(m) not in MODES:
                raise ValueError(f"joint {n}: mode {int(m)} is not one of {MODES}")
            if not np.isfinite(g):
                raise ValueError(f"joint {n}: goal {g} is not finite")


@dataclass
class WheelTrack:
    """Wheel centres in the trackway frame (snake_msgs/WheelTracking)."""

    stamp: float
    name: tuple[str, ...]
    x: FloatArray
    z: FloatArray


@dataclass
class LinkPitchEstimate:
    """Link pitches from the IMU and joint angles (snake_msgs/LinkPitches)."""

    stamp: float
    imu_pitch: float
    pitch: FloatArray = field(default_factory=lambda: np.zeros(0))
