"""Before a robot trial starts any node: are the two serial ports there and ours to open? One message with the fix.

The ports are only looked at (stat and access), never opened: opening the Arduino's port toggles DTR,
which resets the board just before the bridge opens it.
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass

from snake_core.config import SnakeConfig


@dataclass(frozen=True)
class PortProblem:
    key: str  # config key naming the port
    port: str
    what: str  # the device's role
    problem: str
    fix: str

    def message(self) -> str:
        return f"cannot open the {self.what} port {self.port} ({self.key}): {self.problem}. Fix: {self.fix}"


def check_port(key: str, port: str, what: str, plug: str) -> PortProblem | None:
    """None when ``port`` exists, is a character device and this user may read and write it."""
    try:
        st = os.stat(port)
    except FileNotFoundError:
        return PortProblem(
            key, port, what, "no such device", f"{plug}, or set {key} in config/hardware.yaml (docs/hardware.md)"
        )
    except OSError as exc:
        return PortProblem(key, port, what, exc.strerror or str(exc), f"check {port} and {key}")
    if not stat.S_ISCHR(st.st_mode):
        return PortProblem(key, port, what, "not a serial device", f"point {key} at the device (docs/hardware.md)")
    if not os.access(port, os.R_OK | os.W_OK):
        return PortProblem(
            key,
            port,
            what,
            "permission denied",
            "add yourself to the dialout group (sudo usermod -aG dialout $USER) and log in again",
        )
    return None


def check_robot_ports(config: SnakeConfig) -> list[PortProblem]:
    """The Dynamixel bus (U2D2) and the Arduino bridge ports of ``config``."""
    found = [
        check_port("motors.port", config.motors.port, "Dynamixel (U2D2)", "plug in the U2D2 and power the servos"),
        check_port("sensors.port", config.sensors.port, "Arduino FSR/IMU", "plug in the Arduino's USB cable"),
    ]
    return [p for p in found if p is not None]
