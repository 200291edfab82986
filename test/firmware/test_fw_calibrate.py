"""`snake calibrate fsr` (S1.5) end to end against the firmware on simavr, in its calibration mode."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from snake_core.config import load_config
from snake_core.fsr import voltage_from_force
from snake_hw.commands.calibrate import load_sequence

SNAKE = str(Path(sys.executable).parent / "snake")


def test_calibrate_an_ads1015_and_a_mega_channel(simboard, config_copy: Path) -> None:
    cfg = load_config(config_copy)
    fsr = cfg.sensors.fsr
    true = {3: (-0.95, 6.5), 18: (-1.05, 7.3)}  # FSR 3 on ADS1015 U1 AIN2, FSR 18 on the Mega's A1
    board = simboard(pre=["imu off"])  # calibration needs no IMU
    args = ["fsr", "--port", str(board.path), "--config-dir", str(config_copy), "--sensors", "3,18"]
    proc = subprocess.Popen(
        [SNAKE, "calibrate", *args, "--settle", "0.2", "--window", "0.2"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdin is not None and proc.stdout is not None
    prompts, out = 0, []
    for line in proc.stdout:
        out.append(line)
        m = re.match(r"FSR (\d+) .*load ([\d.]+) N", line)
        if m:
            i, load = int(m.group(1)), float(m.group(2))
            k, b = true[i]
            # the operator hangs the masses (the harness sets the divider voltage), then presses Enter
            board.event(f"v {i} {voltage_from_force(load, k, b, fsr.v_ref, fsr.r_m):.6f}")
            proc.stdin.write("\n")
            proc.stdin.flush()
            prompts += 1
        if line.startswith("wrote"):
            break
    assert proc.wait(timeout=120) == 0, proc.stderr.read() if proc.stderr else ""
    assert prompts == 2 * len(load_sequence())
    assert not any("no calibration mode" in line for line in out), "the firmware did not take $CAL"
    new = load_config(config_copy).fsr_calibration.sensors
    for i, (k, b) in true.items():
        assert new[i - 1].k == pytest.approx(k, abs=0.01) and new[i - 1].b == pytest.approx(b, abs=0.08)
        assert new[i - 1].r2 is not None and new[i - 1].r2 > 0.999
    assert new[0].k == cfg.fsr_calibration.sensors[0].k
    board.stop()
    log = [line for _, line in board.lines()]
    assert any(line.startswith("$ACK,CAL,3") for line in log) and any(line.startswith("$ACK,CAL,18") for line in log)
    assert any(line.startswith("$ACK,CAL,0") for line in log), "calibration mode was not ended"
