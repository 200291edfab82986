"""The Arduino line parser: round trips, named errors, the S1.4 conversion, and fuzzing."""

from __future__ import annotations

import contextlib
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from snake_core.config import load_config
from snake_core.fsr import voltage_from_force
from snake_hw.bridge.core import BridgeCore
from snake_hw.bridge.protocol import LineError, LineSplitter, Sample, format_line, parse_line

SAMPLE = Sample(41, 12.345, tuple(0.1 * k for k in range(20)), (1.0, 0.0, 0.0, 0.0))


def test_round_trip() -> None:
    got = parse_line(format_line(SAMPLE))
    assert got.sequence == 41 and got.board_time == pytest.approx(12.345)
    assert got.voltages == pytest.approx(SAMPLE.voltages) and got.quaternion == (1.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda s: s[: len(s) // 2], "checksum"),
        (lambda s: s.replace(b"$SNK", b"$XYZ"), "checksum"),
        (lambda s: b"junk" + s, "start with"),
        (lambda s: s[:-4] + b"00\r\n" if s[-4:-2] != b"00" else s[:-4] + b"11\r\n", "does not match"),
    ],
)
def test_bad_lines_are_named(mutate, message: str) -> None:
    with pytest.raises(LineError, match=message):
        parse_line(mutate(format_line(SAMPLE)))


def test_bridge_counts_gaps_late_and_corrupt() -> None:
    cfg = load_config()
    core = BridgeCore(cfg.sensors, cfg.fsr_calibration, cfg.robot.imu.offset)
    fits = cfg.fsr_calibration.fits
    volts = tuple(voltage_from_force(3.0, k, b, 3.3, 10_000.0) for k, b in fits)
    for seq, arrival in ((0, 1.0), (1, 1.05), (4, 1.2), (5, 1.5)):
        out = core.line(format_line(Sample(seq, arrival - 1.0 if seq != 5 else 0.22, volts, (1, 0, 0, 0))), arrival)
        assert out is not None
    assert core.line(b"$SNK,garbage*00", 2.0) is None
    assert (core.stats.good, core.stats.dropped, core.stats.late, core.stats.corrupt) == (4, 2, 1, 1)
    contact, imu = out
    assert contact.force == pytest.approx([6.0] * 10, rel=1e-3) and all(contact.contact)
    assert imu.pitch == pytest.approx(math.pi / 2)  # identity: the IMU z-axis points straight up


@settings(max_examples=10000, deadline=None)
@given(st.binary(max_size=300))
def test_parser_never_crashes(data: bytes) -> None:
    with contextlib.suppress(LineError):
        parse_line(data)
    splitter = LineSplitter()
    for line in splitter.feed(data):
        with contextlib.suppress(LineError):
            parse_line(line)


@settings(max_examples=1000, deadline=None)
@given(st.integers(0, 0xFFFFFFFF), st.lists(st.floats(0.0, 5.0), min_size=20, max_size=20), st.integers(0, 100))
def test_corrupting_one_byte_is_caught_or_harmless(seq: int, volts: list[float], where: int) -> None:
    line = bytearray(format_line(Sample(seq, 1.0, tuple(volts), (1.0, 0.0, 0.0, 0.0))))
    i = where % (len(line) - 2)
    line[i] ^= 0x01
    try:
        got = parse_line(bytes(line))
    except LineError:
        return
    # a flip the XOR checksum cannot see must at least leave a well-formed sample
    assert len(got.voltages) == 20
