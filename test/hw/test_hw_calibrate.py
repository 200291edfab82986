"""`snake calibrate fsr` driven through its prompts against the emulated board, as an operator would."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from snake_core.config import load_config
from snake_hw.commands.calibrate import CalibrationError, fit_log_log, load_sequence
from snake_hw.emulators.arduino import ArduinoBoard

SNAKE = str(Path(sys.executable).parent / "snake")


def test_load_sequence_is_s15() -> None:
    seq = load_sequence()
    assert seq[:7] == [0.0, 0.98, 1.96, 2.94, 3.92, 4.9, 5.88]
    assert seq[7:] == [4.9, 3.92, 2.94, 1.96, 0.98, 0.0]


def test_fit_recovers_a_power_law_and_refuses_too_few_points() -> None:
    k, b = -0.95, 6.4
    forces = [0.98, 1.96, 2.94, 3.92]
    import math

    rs = [math.exp((math.log(f) - math.log(9.81) - b) / k) for f in forces]
    fk, fb, r2 = fit_log_log([0.0, *forces], [math.inf, *rs])
    assert fk == pytest.approx(k, abs=1e-9) and fb == pytest.approx(b, abs=1e-9) and r2 == pytest.approx(1.0)
    with pytest.raises(CalibrationError, match="a fit needs 3"):
        fit_log_log([0.0, 1.0], [math.inf, 100.0])


def test_help() -> None:
    res = subprocess.run([SNAKE, "calibrate", "--help"], capture_output=True, text=True, timeout=60, check=False)
    assert res.returncode == 0 and "--settle" in res.stdout


def test_calibrate_two_sensors_against_the_board(tmp_path: Path, config_copy: Path) -> None:
    cfg = load_config(config_copy)
    fits = cfg.fsr_calibration.fits
    true = {3: (-0.95, 6.5), 4: (-1.05, 7.3)}
    for i, fit in true.items():
        fits[i - 1] = fit
    with ArduinoBoard(tmp_path / "ttyACM", fits, cfg.sensors.fsr.v_ref, cfg.sensors.fsr.r_m) as board:
        proc = subprocess.Popen(
            [
                SNAKE,
                "calibrate",
                "fsr",
                "--port",
                str(board.path),
                "--config-dir",
                str(config_copy),
                "--sensors",
                "3,4",
                "--settle",
                "0.05",
                "--window",
                "0.12",
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert proc.stdin is not None and proc.stdout is not None
        prompts = 0
        for line in proc.stdout:
            m = re.match(r"FSR (\d+) .*load ([\d.]+) N", line)
            if m:
                # the operator places the masses, then presses Enter
                board.set_load(int(m.group(1)), float(m.group(2)))
                proc.stdin.write("\n")
                proc.stdin.flush()
                prompts += 1
            if line.startswith("wrote"):
                break
        assert proc.wait(timeout=60) == 0, proc.stderr.read() if proc.stderr else ""
    assert prompts == 2 * len(load_sequence())
    new = load_config(config_copy).fsr_calibration.sensors
    for i, (k, b) in true.items():
        assert new[i - 1].k == pytest.approx(k, abs=0.01) and new[i - 1].b == pytest.approx(b, abs=0.08)
        assert new[i - 1].r2 is not None and new[i - 1].r2 > 0.99
    assert new[0].k == cfg.fsr_calibration.sensors[0].k  # sensors not calibrated keep their constants


def test_calibrate_stops_cleanly_when_answers_run_out(tmp_path: Path, config_copy: Path) -> None:
    cfg = load_config(config_copy)
    fits = cfg.fsr_calibration.fits
    answers = tmp_path / "answers.txt"
    answers.write_text("\n\n")
    before = (config_copy / "fsr_calibration.yaml").read_text()
    with ArduinoBoard(tmp_path / "ttyACM", fits) as board:
        res = subprocess.run(
            [
                SNAKE,
                "calibrate",
                "fsr",
                "--port",
                str(board.path),
                "--config-dir",
                str(config_copy),
                "--sensors",
                "1",
                "--settle",
                "0",
                "--window",
                "0.05",
                "--answers",
                str(answers),
            ],
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
    assert res.returncode == 1 and "no more answers" in res.stderr
    assert (config_copy / "fsr_calibration.yaml").read_text() == before
