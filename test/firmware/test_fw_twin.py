"""Twin-driven sensors: a twin trial's voltages and quaternion replayed through the real firmware on simavr."""

from __future__ import annotations

import bisect
import subprocess
import sys
from pathlib import Path

import numpy as np
import serial

from snake_core.kinematics import imu_pitch_from_quaternion
from snake_hw.bridge.protocol import Sample, parse_message

REPO = Path(__file__).resolve().parents[2]

LSB = np.array([0.002] * 16 + [3.3 / 1024] * 4)  # docs/hardware.md: ADS1015 2 mV, Mega 3.3 V / 1024
SLACK = 0.0006


def test_a_twin_trial_replayed_on_the_firmware(simboard, tmp_path) -> None:
    events = tmp_path / "events.txt"
    tool = REPO / "firmware" / "tools" / "twin_events.py"
    res = subprocess.run(
        [sys.executable, str(tool), "--controller", "P+HC", "--case", "i", "--duration", "2", "--out", str(events)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    volts: list[tuple[float, np.ndarray]] = []
    quats: list[tuple[float, tuple[float, ...]]] = []
    for row in events.read_text().splitlines():
        t, what, *args = row.split()
        if what == "vall":
            volts.append((float(t), np.array([float(a) for a in args])))
        elif what == "q":
            quats.append((float(t), tuple(float(a) for a in args)))
    end = volts[-1][0]
    assert end > 2.5 and len(volts) > 40 and len({v.tobytes() for _, v in volts}) > 5, "the twin's forces never changed"

    board = simboard(duration=end + 0.3, events=str(events))
    port = serial.Serial(str(board.path), 115200, timeout=0.2)
    try:
        while board.proc.poll() is None:
            port.read(65536)
    except serial.SerialException:
        pass
    finally:
        port.close()
    samples = [m for m in (parse_message(line.encode()) for _, line in board.lines()) if isinstance(m, Sample)]
    times = [t for t, _ in volts]
    checked = 0
    for s in samples:
        if s.board_time < 1.3:
            continue  # IMU power-on window and the first events
        # the line's conversions run from its due time to ~8 ms later: an event inside that window may or may
        # not be in it, so the reading matches the twin's value at one of the two ends
        ends = [volts[max(bisect.bisect_right(times, s.board_time + dt) - 1, 0)][1] for dt in (0.0, 0.012)]
        err = np.min([np.abs(np.array(s.voltages) - v) for v in ends], axis=0)
        assert np.all(err <= LSB + SLACK), f"line {s.sequence}: off by {err.max():.4f} V at FSR {err.argmax() + 1}"
        qi = max(bisect.bisect_right([t for t, _ in quats], s.board_time) - 1, 0)
        assert s.quaternion is not None
        assert abs(imu_pitch_from_quaternion(*s.quaternion) - imu_pitch_from_quaternion(*quats[qi][1])) < 5e-4
        checked += 1
    assert checked > 25
