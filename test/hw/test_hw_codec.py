"""The Protocol 2.0 codec against the e-manual's example packets, and fuzzed with hypothesis."""

from __future__ import annotations

import contextlib

import pytest
from dynamixel_sdk import PacketHandler
from hypothesis import given, settings
from hypothesis import strategies as st

from snake_hw.dynamixel import protocol as p

H = bytes.fromhex

# Instruction / status pairs printed in the ROBOTIS Protocol 2.0 e-manual.
GOLDEN = [
    ("ping ID 1", p.encode_instruction(1, p.INST_PING), "ff ff fd 00 01 03 00 01 19 4e"),
    ("ping status", p.encode_status(1, 0, H("06 04 26")), "ff ff fd 00 01 07 00 55 00 06 04 26 65 5d"),
    (
        "read 132 x4",
        p.encode_instruction(1, p.INST_READ, H("84 00 04 00")),
        "ff ff fd 00 01 07 00 02 84 00 04 00 1d 15",
    ),
    ("read status", p.encode_status(1, 0, H("a6 00 00 00")), "ff ff fd 00 01 08 00 55 00 a6 00 00 00 8c c0"),
    (
        "write 116=512",
        p.encode_instruction(1, p.INST_WRITE, H("74 00 00 02 00 00")),
        "ff ff fd 00 01 09 00 03 74 00 00 02 00 00 ca 89",
    ),
    ("write status", p.encode_status(1, 0), "ff ff fd 00 01 04 00 55 00 a1 0c"),
    (
        "sync read",
        p.encode_instruction(0xFE, p.INST_SYNC_READ, H("84 00 04 00 01 02")),
        "ff ff fd 00 fe 09 00 82 84 00 04 00 01 02 ce fa",
    ),
    ("sync read ID 2", p.encode_status(2, 0, H("1f 08 00 00")), "ff ff fd 00 02 08 00 55 00 1f 08 00 00 ba be"),
    (
        "sync write",
        p.encode_instruction(0xFE, p.INST_SYNC_WRITE, H("74 00 04 00 01 96 00 00 00 02 aa 00 00 00")),
        "ff ff fd 00 fe 11 00 83 74 00 04 00 01 96 00 00 00 02 aa 00 00 00 82 87",
    ),
    ("reboot", p.encode_instruction(1, p.INST_REBOOT), "ff ff fd 00 01 03 00 08 2f 4e"),
]


@pytest.mark.parametrize(("what", "ours", "manual"), GOLDEN, ids=[g[0] for g in GOLDEN])
def test_golden_packets(what: str, ours: bytes, manual: str) -> None:
    assert ours.hex(" ") == manual, what
    decoded = p.decode(bytes.fromhex(manual))
    assert (
        p.encode_instruction(decoded.id, decoded.instruction, decoded.params) == ours
        or decoded.instruction == p.INST_STATUS
    )


def test_crc_matches_the_sdk_table() -> None:
    sdk = PacketHandler(2.0)
    data = bytes(range(256)) * 3
    assert p.crc16(data) == sdk.updateCRC(0, list(data), len(data))


def test_stuffing_round_trip_and_decode() -> None:
    params = H("ff ff fd 01 ff ff fd")
    packet = p.encode_instruction(3, p.INST_WRITE, params)
    assert H("ff ff fd fd") in packet[7:]
    assert p.decode(packet).params == params


def test_fast_sync_status_keeps_error_bytes() -> None:
    entries = [p.Status(3, 0, H("01 02 03 04")), p.Status(7, 0x80, H("ff ff fd 00")), p.Status(4, 0, H("0a 0b 0c 0d"))]
    packet = p.encode_fast_sync_status(entries)
    assert packet[4] == 0xFE and packet[7] == 0x55
    got = p.decode_fast_sync_status(packet, 4)
    assert got == entries and got[1].alert


def test_errors_are_named() -> None:
    good = bytearray(p.encode_status(1, 0, b"\x01"))
    good[-1] ^= 1
    with pytest.raises(p.ProtocolError, match="CRC"):
        p.decode(bytes(good))
    with pytest.raises(p.ProtocolError, match="header"):
        p.decode(b"\x00" * 12)
    assert p.Status(1, 0x85, b"").describe_error() == "data length error, alert (hardware error)"


@settings(max_examples=10000, deadline=None)
@given(st.binary(max_size=64))
def test_decoder_never_crashes(data: bytes) -> None:
    for candidate in (data, p.HEADER + data):
        with contextlib.suppress(p.ProtocolError):
            p.decode(candidate)
    buffer = bytearray(data)
    while p.take_packet(buffer) is not None:
        pass


@settings(max_examples=2000, deadline=None)
@given(st.integers(0, 252), st.integers(0, 0xFF), st.binary(max_size=40))
def test_status_round_trip(sid: int, error: int, data: bytes) -> None:
    status = p.decode_status(p.encode_status(sid, error, data))
    assert (status.id, status.error, status.data) == (sid, error, data)
