"""The Arduino Mega FSR/IMU board on a pseudo-terminal, sending docs/serial-protocol.md lines at 23 Hz."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path

from snake_core.fsr import voltage_from_force
from snake_core.kinematics import quaternion_from_imu_pitch
from snake_hw.bridge.protocol import N_FSR, Sample, format_line
from snake_hw.emulators.pty_device import EmulatedDevice, PtyError


class BoardError(Exception):
    """An FSR index outside 1..20 was given to the emulator."""


class ArduinoBoard(EmulatedDevice):
    """Loads per FSR (N) become divider voltages through each sensor's true fit; faults are injected per line."""

    def __init__(
        self,
        path: Path,
        fits: Sequence[tuple[float, float]],
        v_ref: float = 3.3,
        r_m: float = 10_000.0,
        rate: float = 23.0,
    ) -> None:
        super().__init__(path, "arduino-emulator")
        self.fits = list(fits)
        self.v_ref = v_ref
        self.r_m = r_m
        self.period = 1.0 / rate
        self.loads = [0.0] * N_FSR
        self.quaternion = quaternion_from_imu_pitch(math.pi - math.radians(15.0))
        self.sequence = 0
        self.sent = 0
        self.garbage_next = b""
        self.cut_next = False
        self.bad_checksum_next = False
        self.skip_next = 0
        self.t0 = time.monotonic()

    def set_load(self, fsr: int, newtons: float) -> None:
        """The force (N) on FSR ``fsr`` (1..20)."""
        if not 1 <= fsr <= N_FSR:
            raise BoardError(f"FSR {fsr} is outside 1..{N_FSR}")
        with self.lock:
            self.loads[fsr - 1] = newtons

    def set_imu_pitch(self, phi_imu: float) -> None:
        with self.lock:
            self.quaternion = quaternion_from_imu_pitch(phi_imu)

    def voltages(self) -> tuple[float, ...]:
        return tuple(
            voltage_from_force(f, k, b, self.v_ref, self.r_m) for f, (k, b) in zip(self.loads, self.fits, strict=True)
        )

    def _run(self) -> None:
        next_time = time.monotonic()
        while not self._stop.is_set():
            next_time += self.period
            self._stop.wait(max(0.0, next_time - time.monotonic()))
            with self.lock:
                sample = Sample(self.sequence, time.monotonic() - self.t0, self.voltages(), self.quaternion)
                self.sequence = (self.sequence + 1) & 0xFFFFFFFF
                if self.skip_next:
                    self.skip_next -= 1
                    continue
                line = bytearray(format_line(sample))
                if self.bad_checksum_next:
                    self.bad_checksum_next = False
                    line[-3] = ord("0") if line[-3] != ord("0") else ord("1")
                if self.cut_next:
                    self.cut_next = False
                    line = line[: len(line) // 2]  # the next line's start completes it: one corrupt line
                line = bytearray(self.garbage_next) + line
                self.garbage_next = b""
                try:
                    self.device.write(bytes(line))
                    self.sent += 1
                except PtyError:
                    pass
