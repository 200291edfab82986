"""The protocol's firmware extensions (status word, replies, commands) and the core's sensor health, ROS-free."""

from __future__ import annotations

import pytest

from snake_core.config import load_config
from snake_hw.bridge.core import STUCK_AFTER, BridgeCore
from snake_hw.bridge.protocol import (
    ST_CALIBRATING,
    ST_IMU_ABSENT,
    ST_IMU_LOST,
    ST_IMU_NODATA,
    LineError,
    Reply,
    Sample,
    checksum,
    format_command,
    format_line,
    parse_line,
    parse_message,
)

CFG = load_config()
Q = (1.0, 0.0, 0.0, 0.0)


def core() -> BridgeCore:
    return BridgeCore(CFG.sensors, CFG.fsr_calibration, CFG.robot.imu.offset)


def line(seq: int, t: float, volts: list[float] | None = None, status: int = 0, q: tuple | None = Q) -> bytes:
    return format_line(Sample(seq, t, tuple(volts or [0.5] * 20), q, status), with_status=True)


def test_status_word_round_trips_and_an_imu_fault_carries_no_orientation() -> None:
    got = parse_line(line(7, 1.0, status=ST_CALIBRATING))
    assert got.status == ST_CALIBRATING and got.quaternion == Q
    for bit in (ST_IMU_ABSENT, ST_IMU_LOST, ST_IMU_NODATA):
        got = parse_line(line(8, 1.0, status=bit | 0x20, q=None))
        assert got.quaternion is None and got.absent_adcs() == [2]
    # the 27-field line of boards without the word still parses, with status 0
    old = parse_line(format_line(Sample(9, 1.0, tuple([0.5] * 20), Q)))
    assert old.status == 0 and old.quaternion == Q


@pytest.mark.parametrize("word", ["1000", "G", "", "12345", "-1"])
def test_unknown_or_malformed_status_words_are_corrupt(word: str) -> None:
    body = line(1, 1.0)[1:].split(b"*")[0].rsplit(b",", 1)[0] + b"," + word.encode()
    raw = b"$" + body + b"*" + f"{checksum(body):02X}".encode() + b"\r\n"
    with pytest.raises(LineError):
        parse_line(raw)


def test_replies_are_kept_not_counted_as_corrupt() -> None:
    body = b"INF,boot,fw=1.0,rate=23,loop_us=7380"
    raw = b"$" + body + b"*" + f"{checksum(body):02X}".encode() + b"\r\n"
    msg = parse_message(raw)
    assert isinstance(msg, Reply) and msg.info() == {"fw": "1.0", "rate": "23", "loop_us": "7380"}
    c = core()
    assert c.line(raw, 0.0) is None
    assert (c.stats.replies, c.stats.corrupt, c.info["fw"]) == (1, 0, "1.0")
    with pytest.raises(LineError, match="is not 'SNK'"):
        parse_line(raw)
    assert format_command("RATE", 23) == b"$RATE,23*" + f"{checksum(b'RATE,23'):02X}".encode() + b"\r\n"
    assert c.greeting() == format_command("RATE", 23) + format_command("INFO")


def test_health_names_imu_faults_and_a_channel_stuck_at_the_rail_only_after_it_held() -> None:
    c = core()
    assert c.health().level == "ok"
    c.line(line(0, 0.0, status=ST_IMU_NODATA, q=None), 0.0)
    assert c.health().level == "warn"
    out = c.line(line(1, 0.05, status=ST_IMU_ABSENT, q=None), 0.05)
    assert out is not None and out[1] is None  # forces still come, no orientation
    h = c.health()
    assert h.level == "error" and [f.code for f in h.faults] == ["imu_absent"]
    c.line(line(2, 0.1, status=ST_IMU_LOST, q=None), 0.1)
    assert [f.code for f in c.health().faults] == ["imu_lost"]

    volts = [0.5] * 20
    volts[17] = 3.299  # FSR 18 at the 3.3 V rail
    t = 1.0
    c.line(line(3, t, volts), t)
    assert c.health().level == "ok", "one line at the rail is an impact, not a fault"
    n = 4
    while t < 1.0 + STUCK_AFTER:
        t += 0.05
        c.line(line(n, t, volts), t)
        n += 1
    h = c.health()
    assert [f.code for f in h.faults] == ["adc_stuck:18"] and "FSR 18" in h.message
    volts[17] = 0.5
    c.line(line(n, t + 0.05, volts), t + 0.05)
    assert c.health().level == "ok"
    c.line(line(n + 1, t + 0.1, status=0x30), t + 0.1)
    assert [f.code for f in c.health().faults] == ["adc_absent:1,2,3,4,5,6,7,8"]
