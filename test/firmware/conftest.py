"""Fixtures of the firmware tests: the firmware's ELF on simavr (build/firmware/simboard) on a pty."""

from __future__ import annotations

import importlib.util
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import pytest

REPO = Path(__file__).resolve().parents[2]
OUT = REPO / "build" / "firmware"
ELF = OUT / "snake_fsr_imu.elf"
SIMBOARD = OUT / "simboard"

# the node and listener fixtures of the hardware tests, shared rather than copied
_spec = importlib.util.spec_from_file_location("hw_fixtures", REPO / "test" / "hw" / "conftest.py")
assert _spec is not None and _spec.loader is not None
_hw = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_hw)
listener = _hw.listener
start_node = _hw.start_node


@pytest.fixture(scope="session")
def firmware() -> Path:
    """The built firmware; `make test` builds it first, a bare pytest run builds it here."""
    res = subprocess.run(["make", "-s", "firmware"], cwd=REPO, capture_output=True, text=True, check=False)
    assert res.returncode == 0, f"make firmware failed:\n{res.stdout}\n{res.stderr}"
    return ELF


class SimBoard:
    """simboard running the firmware: events go to its stdin, every UART line lands in its log."""

    def __init__(self, tmp: Path, pre: list[str], speed: float, duration: float = 0.0, events: str = "-") -> None:
        self.path = tmp / "ttyACM_sim"
        self.log_path = tmp / "simboard.log"
        args = [str(SIMBOARD), "--elf", str(ELF), "--pty", str(self.path), "--events", events]
        args += ["--log", str(self.log_path), "--speed", str(speed)]
        for event in pre:
            args += ["--pre", event]
        if duration:
            args += ["--duration", str(duration)]
        self.stderr_path = tmp / "simboard.err"
        self._err: IO[str] = self.stderr_path.open("w")
        self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stderr=self._err, text=True)
        deadline = time.monotonic() + 10.0
        while not self.path.exists():
            assert self.proc.poll() is None, f"simboard exited: {self.stderr_path.read_text()}"
            assert time.monotonic() < deadline, "simboard never made its pty"
            time.sleep(0.02)

    def event(self, text: str) -> None:
        """An event that acts at once (docs in firmware/harness/simboard.c)."""
        assert self.proc.stdin is not None
        self.proc.stdin.write(f"0 {text}\n")
        self.proc.stdin.flush()

    def lines(self) -> list[tuple[float, str]]:
        """(simulated s of its '$', line) for every complete line the board sent so far."""
        out = []
        for row in self.log_path.read_text().splitlines():
            stamp, _, line = row.partition(" ")
            if stamp.isdigit():
                out.append((int(stamp) * 1e-6, line))
        return out

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5.0)
        self._err.close()
        return self.stderr_path.read_text()


@pytest.fixture
def simboard(firmware: Path, tmp_path: Path) -> Iterator[type[SimBoard]]:
    """Start boards with ``simboard(tmp, pre=[...], speed=...)``; all are stopped after the test."""
    started: list[SimBoard] = []

    def start(pre: list[str] | None = None, speed: float = 0.0, duration: float = 0.0, events: str = "-") -> SimBoard:
        board = SimBoard(tmp_path, pre or [], speed, duration, events)
        started.append(board)
        return board

    yield start  # type: ignore[misc]
    for board in started:
        print(board.stop())
