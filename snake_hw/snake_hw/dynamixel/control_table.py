"""The XM430 control-table addresses, raw units and the joint angle <-> tick mapping this driver uses."""

from __future__ import annotations

import math
from dataclasses import dataclass

from snake_core.signals import (
    HW_ERROR_ELECTRICAL_SHOCK,
    HW_ERROR_ENCODER,
    HW_ERROR_INPUT_VOLTAGE,
    HW_ERROR_OVERHEATING,
    HW_ERROR_OVERLOAD,
    MODE_CURRENT,
    MODE_POSITION,
    MODE_VELOCITY,
)

# EEPROM area (written with torque off only)
MODEL_NUMBER = 0  # 2 bytes
FIRMWARE_VERSION = 6  # 1 byte
ID = 7
BAUD_RATE = 8  # 1 byte, code below
RETURN_DELAY_TIME = 9  # 1 byte, 2 us steps
OPERATING_MODE = 11  # 1 byte
CURRENT_LIMIT = 38  # 2 bytes, current units
# RAM area
TORQUE_ENABLE = 64  # 1 byte
HARDWARE_ERROR_STATUS = 70  # 1 byte
POSITION_D_GAIN = 80  # 2 bytes
POSITION_I_GAIN = 82
POSITION_P_GAIN = 84
BUS_WATCHDOG = 98  # 1 byte, 20 ms steps; reads -1 (0xFF) once tripped
GOAL_CURRENT = 102  # 2 bytes signed
GOAL_VELOCITY = 104  # 4 bytes signed
PROFILE_ACCELERATION = 108  # 4 bytes
PROFILE_VELOCITY = 112  # 4 bytes
GOAL_POSITION = 116  # 4 bytes signed
PRESENT_CURRENT = 126  # 2 bytes signed
PRESENT_VELOCITY = 128  # 4 bytes signed
PRESENT_POSITION = 132  # 4 bytes signed
PRESENT_INPUT_VOLTAGE = 144  # 2 bytes
PRESENT_TEMPERATURE = 146  # 1 byte

# The per-cycle read: Present Current (126), Velocity (128) and Position (132) are contiguous.
STATE_START = PRESENT_CURRENT
STATE_LENGTH = PRESENT_POSITION + 4 - PRESENT_CURRENT  # 10 bytes
# Goals: Goal Current (102) .. Goal Position (116..119) are contiguous, Profile (108, 112) between them.
GOAL_SPAN = {MODE_CURRENT: (GOAL_CURRENT, 2), MODE_VELOCITY: (GOAL_VELOCITY, 4), MODE_POSITION: (GOAL_POSITION, 4)}

FAST_SYNC_FIRMWARE = 45  # X-series firmware from which Fast Sync Read (0x8A) exists

BAUD_CODES = {
    9600: 0,
    57600: 1,
    115200: 2,
    1_000_000: 3,
    2_000_000: 4,
    3_000_000: 5,
    4_000_000: 6,
    4_500_000: 7,
}

TICKS_PER_REV = 4096
RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_REV
AMPERE_PER_UNIT = 2.69e-3  # Present/Goal Current unit of the XM430
RAD_S_PER_UNIT = 0.229 * 2.0 * math.pi / 60.0  # Present/Goal Velocity unit, 0.229 rpm
VOLT_PER_UNIT = 0.1
WATCHDOG_STEP = 0.02  # s

HARDWARE_ERRORS = {
    HW_ERROR_INPUT_VOLTAGE: "input voltage",
    HW_ERROR_OVERHEATING: "overheating",
    HW_ERROR_ENCODER: "motor encoder",
    HW_ERROR_ELECTRICAL_SHOCK: "electrical shock",
    HW_ERROR_OVERLOAD: "overload",
}


def describe_hardware_error(bits: int) -> str:
    """The Hardware Error Status (addr 70) bits in words."""
    names = [name for bit, name in HARDWARE_ERRORS.items() if bits & bit]
    return ", ".join(names) if names else "none"


@dataclass(frozen=True)
class JointMap:
    """One servo's joint: theta = direction * (ticks - zero) * RAD_PER_TICK (docs/hardware.md)."""

    name: str
    id: int
    zero: int = 2048
    direction: int = 1

    def ticks(self, angle: float) -> int:
        return self.zero + self.direction * round(angle / RAD_PER_TICK)

    def angle(self, ticks: int) -> float:
        return self.direction * (ticks - self.zero) * RAD_PER_TICK

    def current_units(self, amperes: float) -> int:
        return self.direction * round(amperes / AMPERE_PER_UNIT)

    def amperes(self, units: int) -> float:
        return self.direction * units * AMPERE_PER_UNIT

    def velocity_units(self, rad_s: float) -> int:
        return self.direction * round(rad_s / RAD_S_PER_UNIT)

    def rad_s(self, units: int) -> float:
        return self.direction * units * RAD_S_PER_UNIT
