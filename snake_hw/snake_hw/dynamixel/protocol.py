"""Dynamixel Protocol 2.0 packets: CRC-16, byte stuffing, instruction and status packets (ROBOTIS e-manual)."""

from __future__ import annotations

from dataclasses import dataclass

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_ID = 0xFC

INST_PING = 0x01
INST_READ = 0x02
INST_WRITE = 0x03
INST_REBOOT = 0x08
INST_STATUS = 0x55
INST_SYNC_READ = 0x82
INST_SYNC_WRITE = 0x83
INST_FAST_SYNC_READ = 0x8A

ERROR_ALERT = 0x80  # the status error byte's alert bit: look at Hardware Error Status (addr 70)
ERROR_NAMES = {
    1: "result fail",
    2: "instruction error",
    3: "CRC error",
    4: "data range error",
    5: "data length error",
    6: "data limit error",
    7: "access error",
}

# Longest packet either side ever sends: 20 servos x 18 goal bytes of a Sync Write is ~400 bytes.
MAX_LENGTH = 1024


class ProtocolError(Exception):
    """A byte string is not a valid Protocol 2.0 packet (header, length, CRC or layout)."""


def _crc_table() -> tuple[int, ...]:
    # CRC-16 of the e-manual: polynomial x^16 + x^15 + x^2 + 1 (0x8005), not reflected, initial value 0
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_TABLE = _crc_table()


def crc16(data: bytes | bytearray, crc: int = 0) -> int:
    """The Protocol 2.0 CRC over ``data``, continuing from ``crc``."""
    for byte in data:
        crc = ((crc << 8) ^ _TABLE[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def stuff(region: bytes) -> bytes:
    """Insert 0xFD after every FF FF FD so the payload never looks like a header."""
    out = bytearray()
    for byte in region:
        out.append(byte)
        if byte == 0xFD and out[-3:] == b"\xff\xff\xfd" and len(out) >= 3:
            out.append(0xFD)
    return bytes(out)


def unstuff(region: bytes) -> bytes:
    """Remove the 0xFD that stuff() added after each FF FF FD."""
    out = bytearray()
    i = 0
    while i < len(region):
        byte = region[i]
        out.append(byte)
        if byte == 0xFD and out[-3:] == b"\xff\xff\xfd" and i + 1 < len(region) and region[i + 1] == 0xFD:
            i += 1
        i += 1
    return bytes(out)


def _frame(packet_id: int, region: bytes) -> bytes:
    stuffed = stuff(region)
    length = len(stuffed) + 2
    body = HEADER + bytes([packet_id, length & 0xFF, length >> 8]) + stuffed
    crc = crc16(body)
    return body + bytes([crc & 0xFF, crc >> 8])


def encode_instruction(packet_id: int, instruction: int, params: bytes = b"") -> bytes:
    """An instruction packet, stuffed and with its CRC."""
    if not 0 <= packet_id <= BROADCAST_ID:
        raise ProtocolError(f"ID {packet_id} is outside 0..254")
    return _frame(packet_id, bytes([instruction]) + params)


def encode_status(packet_id: int, error: int, params: bytes = b"") -> bytes:
    """A status packet (instruction 0x55) as a servo sends it."""
    return _frame(packet_id, bytes([INST_STATUS, error & 0xFF]) + params)


@dataclass(frozen=True)
class Packet:
    """A decoded packet: for a status packet ``instruction`` is 0x55 and ``params`` begins with the error."""

    id: int
    instruction: int
    params: bytes


@dataclass(frozen=True)
class Status:
    """One servo's answer: its error byte and data."""

    id: int
    error: int
    data: bytes

    @property
    def alert(self) -> bool:
        return bool(self.error & ERROR_ALERT)

    @property
    def error_number(self) -> int:
        return self.error & 0x7F

    def describe_error(self) -> str:
        parts = [ERROR_NAMES.get(self.error_number, f"error {self.error_number}")] if self.error_number else []
        if self.alert:
            parts.append("alert (hardware error)")
        return ", ".join(parts) or "ok"


def decode(packet: bytes | bytearray) -> Packet:
    """Check header, length and CRC of one complete packet and return it unstuffed."""
    raw = bytes(packet)
    if len(raw) < 10:
        raise ProtocolError(f"packet of {len(raw)} bytes is shorter than the 10 of the smallest packet")
    if raw[:4] != HEADER:
        raise ProtocolError(f"header {raw[:4].hex(' ')} is not ff ff fd 00")
    length = raw[5] | (raw[6] << 8)
    if length < 3 or length > MAX_LENGTH:
        raise ProtocolError(f"length field {length} is outside 3..{MAX_LENGTH}")
    if len(raw) != 7 + length:
        raise ProtocolError(f"length field says {7 + length} bytes, packet has {len(raw)}")
    crc = raw[-2] | (raw[-1] << 8)
    if crc16(raw[:-2]) != crc:
        raise ProtocolError(f"CRC {crc:04x} does not match the computed {crc16(raw[:-2]):04x}")
    region = unstuff(raw[7:-2])
    return Packet(id=raw[4], instruction=region[0], params=region[1:])


def decode_status(packet: bytes | bytearray) -> Status:
    """A status packet's ID, error byte and data."""
    p = decode(packet)
    if p.instruction != INST_STATUS or not p.params:
        raise ProtocolError(f"instruction 0x{p.instruction:02x} is not a status packet (0x55 with an error byte)")
    return Status(id=p.id, error=p.params[0], data=p.params[1:])


def encode_fast_sync_status(entries: list[Status]) -> bytes:
    """The single status packet that answers a Fast Sync Read: per servo error, ID, data and a CRC.

    Each servo's CRC covers the packet up to its data; the last servo's CRC is the packet's CRC.
    """
    region = bytearray([INST_STATUS])
    for k, e in enumerate(entries):
        region += bytes([e.error & 0xFF, e.id]) + e.data
        if k < len(entries) - 1:
            partial = crc16(HEADER + bytes([BROADCAST_ID, 0, 0]) + region)
            region += bytes([partial & 0xFF, partial >> 8])
    return _frame(BROADCAST_ID, bytes(region))


def decode_fast_sync_status(packet: bytes | bytearray, data_length: int) -> list[Status]:
    """Split a Fast Sync Read status packet into per-servo answers (error byte kept)."""
    p = decode(packet)
    if p.instruction != INST_STATUS or p.id != BROADCAST_ID:
        raise ProtocolError(f"ID {p.id} / instruction 0x{p.instruction:02x} is not a Fast Sync Read status")
    step = data_length + 4
    body = p.params + b"\x00\x00"  # the last servo's CRC is the packet CRC, already stripped
    if len(body) % step:
        raise ProtocolError(f"{len(p.params)} status bytes do not split into {data_length}-byte servo entries")
    return [
        Status(id=body[i + 1], error=body[i], data=body[i + 2 : i + 2 + data_length]) for i in range(0, len(body), step)
    ]


def take_packet(buffer: bytearray) -> bytes | None:
    """Cut the first complete packet from a byte stream, dropping any garbage before a header.

    Returns None when more bytes are needed; a packet whose CRC fails is returned as is for decode()
    to reject, so a receiver can count it.
    """
    while True:
        start = buffer.find(HEADER)
        if start < 0:
            # keep a possible partial header at the end
            del buffer[: max(0, len(buffer) - 3)]
            return None
        del buffer[:start]
        if len(buffer) < 7:
            return None
        length = buffer[5] | (buffer[6] << 8)
        if length < 3 or length > MAX_LENGTH:
            del buffer[:1]
            continue
        if len(buffer) < 7 + length:
            return None
        packet = bytes(buffer[: 7 + length])
        del buffer[: 7 + length]
        return packet


def u16(value: int) -> bytes:
    return (value & 0xFFFF).to_bytes(2, "little")


def u32(value: int) -> bytes:
    return (value & 0xFFFFFFFF).to_bytes(4, "little")


def signed(data: bytes, offset: int, size: int) -> int:
    """A little-endian two's-complement field of ``size`` bytes."""
    return int.from_bytes(data[offset : offset + size], "little", signed=True)


def unsigned(data: bytes, offset: int, size: int) -> int:
    return int.from_bytes(data[offset : offset + size], "little", signed=False)
