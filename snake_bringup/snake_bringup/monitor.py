"""What the operator sees while a trial runs: a live status line on a terminal, plain lines when piped.

ROS-free: the launcher feeds it snapshots (from /trial_status and /diagnostics, see trialwatch) and the
WARN/ERROR lines of the nodes' logs; repeated identical lines are rate-limited, and every time printed
names its clock.
"""

from __future__ import annotations

import os
import re
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

PHASES = {0: "WAITING", 1: "CLIMBING", 2: "SETTLING", 3: "RUNNING", 4: "ENDED"}
PIPED_PERIOD = 5.0  # s of wall time between plain status lines when not on a terminal
TTY_PERIOD = 0.25  # s between redraws of the live line
REPEAT_PERIOD = 10.0  # s: an identical line is shown once per this, with the count of those held back


@dataclass(frozen=True)
class Snapshot:
    """The trial as the launcher last heard of it."""

    phase: int = 0
    elapsed: float = 0.0  # s since the controller started, on the nodes' clock
    distance: float = 0.0  # m, head wheel forward travel
    stalls: int = 0
    dropped: int = 0  # messages the recorder dropped plus serial lines the bridge dropped
    heard: bool = False  # any /trial_status received yet


def clock_name(hardware: str) -> str:
    """The clock the nodes keep: simulated time on the twin, the PC's wall clock on the robot."""
    return "sim clock" if hardware == "sim" else "wall clock"


def status_text(s: Snapshot, clock: str, wall: float) -> str:
    """One status line, every time with its clock."""
    if not s.heard:
        return f"starting the nodes ... {wall:5.1f} s (wall clock)"
    phase = PHASES.get(s.phase, f"phase {s.phase}")
    return (
        f"{phase:<8} trial time {s.elapsed:6.1f} s ({clock})  head {100 * s.distance:+6.1f} cm  "
        f"stalls {s.stalls}  dropped {s.dropped}  [{wall:5.0f} s wall clock]"
    )


class LineLimiter:
    """Lets a line through once per ``period``; repeats in between are counted and reported with the next one."""

    def __init__(self, period: float = REPEAT_PERIOD, now: Callable[[], float] = time.monotonic) -> None:
        self.period = period
        self.now = now
        self._last: dict[str, float] = {}
        self._held: dict[str, int] = {}

    def admit(self, line: str) -> str | None:
        """The text to print for ``line`` now, or None to hold it back."""
        t = self.now()
        last = self._last.get(line)
        if last is not None and t - last < self.period:
            self._held[line] = self._held.get(line, 0) + 1
            return None
        self._last[line] = t
        held = self._held.pop(line, 0)
        return f"{line}  (repeated {held} more times in {self.period:.0f} s)" if held else line

    def held(self) -> dict[str, int]:
        """Lines held back since they were last shown, with their counts."""
        return dict(self._held)


_ROS_LINE = re.compile(r"^\[(?P<level>[A-Z]+)\]\s*\[(?P<stamp>[0-9.]+)\]\s*\[(?P<node>[^\]]+)\]:\s*(?P<text>.*)$")


def log_event(line: str) -> tuple[str, str, str] | None:
    """(level, node, text) of an rcutils console line at WARN or above; None for INFO/DEBUG or other text.

    The epoch stamp is dropped: the status line already says the time, on a named clock.
    """
    m = _ROS_LINE.match(line.strip())
    if m is None or m["level"] not in ("WARN", "ERROR", "FATAL"):
        return None
    return m["level"], m["node"], m["text"]


class LogTail:
    """New complete lines of a growing log file."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._offset = 0
        self._partial = b""

    def lines(self) -> list[str]:
        try:
            with self.path.open("rb") as f:
                f.seek(self._offset)
                data = f.read()
        except OSError:
            return []
        self._offset += len(data)
        data = self._partial + data
        *complete, self._partial = data.split(b"\n")
        return [c.decode("utf-8", "replace") for c in complete]


class Console:
    """Writes the live line (terminal) or plain status lines (pipe), and log lines above it."""

    def __init__(self, stream: TextIO, hardware: str, tty: bool | None = None) -> None:
        self.stream = stream
        self.clock = clock_name(hardware)
        self.tty = stream.isatty() if tty is None else tty
        self.limiter = LineLimiter()
        self._start = time.monotonic()
        self._last_draw = -1e9
        self._last_phase: int | None = None
        self._live = False

    def _width(self) -> int:
        return max(40, shutil.get_terminal_size((100, 24)).columns - 1)

    def status(self, s: Snapshot, force: bool = False) -> None:
        """Redraw the live line (terminal) or print a plain line on a phase change or every few seconds."""
        now = time.monotonic()
        wall = now - self._start
        text = status_text(s, self.clock, wall)
        if self.tty:
            if force or now - self._last_draw >= TTY_PERIOD:
                self.stream.write("\r\x1b[2K" + text[: self._width()])
                self.stream.flush()
                self._live = True
                self._last_draw = now
            return
        changed = s.heard and s.phase != self._last_phase
        if force or changed or now - self._last_draw >= PIPED_PERIOD:
            self.stream.write(text + "\n")
            self.stream.flush()
            self._last_draw = now
            self._last_phase = s.phase if s.heard else self._last_phase

    def line(self, text: str) -> None:
        """A message above the live line, rate-limited when it repeats."""
        shown = self.limiter.admit(text)
        if shown is None:
            return
        if self._live:
            self.stream.write("\r\x1b[2K")
        self.stream.write(shown + "\n")
        self.stream.flush()
        self._last_draw = -1e9  # redraw the live line right away

    def close(self) -> None:
        """End the live line so what follows starts on a fresh line."""
        if self._live:
            self.stream.write("\n")
            self.stream.flush()
            self._live = False


def stdout_is_terminal() -> bool:
    return os.isatty(1)
