"""A thread that reads lines from the Arduino's serial port and reopens it after the cable comes back."""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable

import serial

from snake_hw.bridge.protocol import BOOT_BANNER, LineSplitter


class ReaderError(Exception):
    """The serial reader was misused (started twice)."""


class SerialLineReader:
    """Calls ``on_line(line, arrival)`` for every line, ``on_state(connected, why)`` when the port comes and goes."""

    def __init__(
        self,
        port: str,
        baud: int,
        on_line: Callable[[bytes, float], None],
        clock: Callable[[], float],
        on_state: Callable[[bool, str], None],
        reopen_period: float = 0.5,
        greeting: bytes = b"",
    ) -> None:
        self.port = port
        self.baud = baud
        self.on_line = on_line
        self.clock = clock
        self.on_state = on_state
        self.reopen_period = reopen_period
        self.greeting = greeting  # written after every open and every boot banner of the board
        self.connected = False
        self.opens = 0
        self.splitter = LineSplitter()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        if self._thread is not None:
            raise ReaderError("reader already started")
        self._thread = threading.Thread(target=self._run, name="fsr-imu-serial", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        last_problem = ""
        while not self._stop.is_set():
            try:
                # timeout bounds each read so stop() is noticed; lines are stamped as they arrive
                port = serial.Serial(self.port, self.baud, timeout=0.05)
            except (serial.SerialException, OSError, ValueError) as exc:
                problem = f"cannot open {self.port}: {exc}"
                if problem != last_problem:
                    self.on_state(False, problem)
                    last_problem = problem
                self._stop.wait(self.reopen_period)
                continue
            self.opens += 1
            self.connected = True
            last_problem = ""
            self.splitter = LineSplitter()
            self.on_state(True, f"{self.port} open")
            try:
                if self.greeting:
                    port.write(self.greeting)
                fresh = True
                while not self._stop.is_set():
                    data = port.read(4096)
                    if not data:
                        continue
                    arrival = self.clock()
                    if fresh:
                        # opening flushes the input: the first bytes may end a line whose start is gone
                        fresh = False
                        if not data.startswith(b"$") and b"\n" in data:
                            data = data[data.index(b"\n") + 1 :]
                    for line in self.splitter.feed(data):
                        if BOOT_BANNER in line and self.greeting:
                            # the board restarted (a DTR reset on open does that to a Mega): say it again;
                            # a reset mid-line glues the banner to the cut line, hence "in", not startswith
                            port.write(self.greeting)
                        self.on_line(line, arrival)
            except (serial.SerialException, OSError) as exc:
                self.connected = False
                last_problem = f"lost {self.port}: {exc}"
                self.on_state(False, last_problem)
            finally:
                self.connected = False
                with contextlib.suppress(serial.SerialException, OSError):
                    port.close()
            time.sleep(0.01)
