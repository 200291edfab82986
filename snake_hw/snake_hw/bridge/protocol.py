"""The Arduino line protocol of docs/serial-protocol.md: one ASCII line per sample, XOR checksum."""

from __future__ import annotations

import math
from dataclasses import dataclass

N_FSR = 20
PREFIX = "$SNK"
MAX_LINE = 512  # bytes; a longer run without a newline is garbage
N_FIELDS = 1 + 2 + N_FSR + 4  # tag, sequence, board time, 20 voltages, quaternion


class LineError(Exception):
    """A serial line is not a valid sample line; the message says what was wrong."""


@dataclass(frozen=True)
class Sample:
    """One board sample: sequence number, board time (s), 20 FSR divider voltages (V), orientation (w, x, y, z)."""

    sequence: int
    board_time: float
    voltages: tuple[float, ...]
    quaternion: tuple[float, float, float, float]


def checksum(body: bytes) -> int:
    """XOR of the bytes between '$' and '*', as NMEA 0183 does."""
    value = 0
    for byte in body:
        value ^= byte
    return value


def format_line(sample: Sample) -> bytes:
    """The line the board sends for ``sample`` (used by the emulator and the tests)."""
    fields = [
        PREFIX[1:],
        str(sample.sequence & 0xFFFFFFFF),
        str(round(sample.board_time * 1000.0) & 0xFFFFFFFF),
        *(f"{v:.4f}" for v in sample.voltages),
        *(f"{q:.5f}" for q in sample.quaternion),
    ]
    body = ",".join(fields).encode("ascii")
    return b"$" + body + b"*" + f"{checksum(body):02X}".encode("ascii") + b"\r\n"


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise LineError(f"{what} {text[:20]!r} is not a number") from None
    if not math.isfinite(value):
        raise LineError(f"{what} {text[:20]!r} is not finite")
    return value


def parse_line(raw: bytes) -> Sample:
    """Parse one line (without or with its CR LF); raises LineError, never anything else."""
    line = raw.strip(b"\r\n \x00")
    if len(line) > MAX_LINE:
        raise LineError(f"line of {len(line)} bytes is longer than {MAX_LINE}")
    if not line.startswith(b"$"):
        raise LineError(f"line does not start with '$': {line[:16]!r}")
    star = line.rfind(b"*")
    if star < 0 or len(line) - star != 3:
        raise LineError("no '*' followed by a two-digit checksum at the end (cut line?)")
    body, given = line[1:star], line[star + 1 :]
    try:
        expected = int(given.decode("ascii"), 16)
    except (UnicodeDecodeError, ValueError):
        raise LineError(f"checksum {given!r} is not two hex digits") from None
    if checksum(body) != expected:
        raise LineError(f"checksum {expected:02X} does not match the computed {checksum(body):02X}")
    try:
        text = body.decode("ascii")
    except UnicodeDecodeError:
        raise LineError("line holds non-ASCII bytes") from None
    fields = text.split(",")
    if fields[0] != PREFIX[1:]:
        raise LineError(f"tag {fields[0][:10]!r} is not {PREFIX[1:]!r}")
    if len(fields) != N_FIELDS:
        raise LineError(f"{len(fields)} fields, a sample line has {N_FIELDS}")
    if not (fields[1].isdigit() and fields[2].isdigit()):
        raise LineError(f"sequence {fields[1][:12]!r} or board time {fields[2][:12]!r} is not an unsigned integer")
    sequence, board_ms = int(fields[1]), int(fields[2])
    if sequence > 0xFFFFFFFF or board_ms > 0xFFFFFFFF:
        raise LineError("sequence or board time exceeds 32 bits")
    voltages = tuple(_number(f, f"FSR {k + 1} voltage") for k, f in enumerate(fields[3 : 3 + N_FSR]))
    for k, v in enumerate(voltages):
        if not -0.1 <= v <= 5.5:
            raise LineError(f"FSR {k + 1} voltage {v:g} V is outside the ADC range 0..5 V")
    q = tuple(_number(f, "quaternion component") for f in fields[3 + N_FSR :])
    norm = math.sqrt(sum(c * c for c in q))
    if not 0.9 < norm < 1.1:
        raise LineError(f"orientation quaternion has norm {norm:.3g}, not 1")
    w, x, y, z = (c / norm for c in q)
    return Sample(sequence, board_ms / 1000.0, voltages, (w, x, y, z))


class LineSplitter:
    """Cuts a byte stream into lines; a run longer than MAX_LINE without a newline is dropped as one bad line."""

    def __init__(self) -> None:
        self.buffer = bytearray()
        self.overlong = 0

    def feed(self, data: bytes) -> list[bytes]:
        self.buffer += data
        lines = []
        while (end := self.buffer.find(b"\n")) >= 0:
            lines.append(bytes(self.buffer[:end]))
            del self.buffer[: end + 1]
        if len(self.buffer) > MAX_LINE:
            self.buffer.clear()
            self.overlong += 1
        return lines
