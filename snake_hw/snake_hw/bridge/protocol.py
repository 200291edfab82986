"""The Arduino line protocol of docs/serial-protocol.md: one ASCII line per sample, XOR checksum."""

from __future__ import annotations

import math
from dataclasses import dataclass

N_FSR = 20
PREFIX = "$SNK"
MAX_LINE = 512  # bytes; a longer run without a newline is garbage
N_FIELDS_V1 = 1 + 2 + N_FSR + 4  # tag, sequence, board time, 20 voltages, quaternion
N_FIELDS = N_FIELDS_V1 + 1  # ... and the status word (firmware/; boards without it send N_FIELDS_V1)
REPLY_TAGS = ("ACK", "ERR", "INF")  # the board's answers to commands and its start-up banner
BOOT_BANNER = b"$INF,boot,"  # the first line after a reset

# status word bits (docs/serial-protocol.md "Status field")
ST_IMU_ABSENT = 0x001  # no BNO055 chip id since the board started
ST_IMU_LOST = 0x002  # the BNO055 answered before and does not now, or left its fusion mode
ST_IMU_NODATA = 0x004  # no orientation in this line, not a fault yet (start-up, one missed read)
ST_IMU_MASK = ST_IMU_ABSENT | ST_IMU_LOST | ST_IMU_NODATA
ST_ADS_SHIFT = 4  # bits 4..7: ADS1015 U1..U4 did not answer (FSR 4c+1..4c+4 read 0)
ST_CALIBRATING = 0x100  # one FSR oversampled for `snake calibrate fsr`
ST_KNOWN = ST_IMU_MASK | (0xF << ST_ADS_SHIFT) | ST_CALIBRATING


class LineError(Exception):
    """A serial line is not a valid sample line; the message says what was wrong."""


@dataclass(frozen=True)
class Sample:
    """One board sample: sequence, board time (s), 20 divider voltages (V), orientation (w, x, y, z), status.

    ``quaternion`` is None when the status word says the IMU gave no orientation for this line."""

    sequence: int
    board_time: float
    voltages: tuple[float, ...]
    quaternion: tuple[float, float, float, float] | None
    status: int = 0

    def absent_adcs(self) -> list[int]:
        """The ADS1015 chips (1..4) the board reports silent."""
        return [c + 1 for c in range(4) if self.status >> (ST_ADS_SHIFT + c) & 1]


@dataclass(frozen=True)
class Reply:
    """A board line that is not a sample: ``$ACK``/``$ERR`` to a command, ``$INF`` key=value banner."""

    tag: str
    fields: tuple[str, ...]

    def info(self) -> dict[str, str]:
        return dict(f.partition("=")[::2] for f in self.fields if "=" in f)


def checksum(body: bytes) -> int:
    """XOR of the bytes between '$' and '*', as NMEA 0183 does."""
    value = 0
    for byte in body:
        value ^= byte
    return value


def _framed(body: bytes) -> bytes:
    return b"$" + body + b"*" + f"{checksum(body):02X}".encode("ascii") + b"\r\n"


def format_line(sample: Sample, with_status: bool = False) -> bytes:
    """The line a board sends for ``sample``: the 27-field form, or with the firmware's status word."""
    quaternion = sample.quaternion if sample.quaternion is not None else (0.0, 0.0, 0.0, 0.0)
    fields = [
        PREFIX[1:],
        str(sample.sequence & 0xFFFFFFFF),
        str(round(sample.board_time * 1000.0) & 0xFFFFFFFF),
        *(f"{v:.4f}" for v in sample.voltages),
        *(f"{q:.5f}" for q in quaternion),
    ]
    if with_status:
        fields.append(f"{sample.status:X}")
    return _framed(",".join(fields).encode("ascii"))


def format_command(*fields: object) -> bytes:
    """A host -> board command line, e.g. ``format_command("RATE", 50)`` -> ``$RATE,50*CC\\r\\n``."""
    return _framed(",".join(str(f) for f in fields).encode("ascii"))


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise LineError(f"{what} {text[:20]!r} is not a number") from None
    if not math.isfinite(value):
        raise LineError(f"{what} {text[:20]!r} is not finite")
    return value


def parse_line(raw: bytes) -> Sample:
    """Parse one sample line (without or with its CR LF); raises LineError, never anything else."""
    message = parse_message(raw)
    if isinstance(message, Reply):
        raise LineError(f"tag {message.tag!r} is not {PREFIX[1:]!r}")
    return message


def parse_message(raw: bytes) -> Sample | Reply:
    """A sample line or one of the board's replies; raises LineError, never anything else."""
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
    if fields[0] in REPLY_TAGS:
        return Reply(fields[0], tuple(fields[1:]))
    if fields[0] != PREFIX[1:]:
        raise LineError(f"tag {fields[0][:10]!r} is not {PREFIX[1:]!r}")
    if len(fields) not in (N_FIELDS_V1, N_FIELDS):
        raise LineError(f"{len(fields)} fields, a sample line has {N_FIELDS_V1} or {N_FIELDS} with status")
    status = 0
    if len(fields) == N_FIELDS:
        word = fields.pop()
        try:
            status = int(word, 16) if 0 < len(word) <= 4 else -1
        except ValueError:
            status = -1
        if status < 0 or status & ~ST_KNOWN:
            raise LineError(f"status word {word[:8]!r} is not hex of the documented bits")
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
    if status & ST_IMU_MASK:
        return Sample(sequence, board_ms / 1000.0, voltages, None, status)
    norm = math.sqrt(sum(c * c for c in q))
    if not 0.9 < norm < 1.1:
        raise LineError(f"orientation quaternion has norm {norm:.3g}, not 1")
    w, x, y, z = (c / norm for c in q)
    return Sample(sequence, board_ms / 1000.0, voltages, (w, x, y, z), status)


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
