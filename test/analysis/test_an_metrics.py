"""Per-trial metrics (S3.1, S4.1-S4.2) on synthetic bags with known answers."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from snake_analysis.metrics import Constants
from snake_analysis.synth import SyntheticTrial, write_trial
from snake_analysis.trial import analyze_trial, load_trial

K = Constants.from_config()


@pytest.mark.parametrize("height", [0.0, 0.012, 0.05])
def test_an_metrics_clearance_of_wheels_at_known_height(tmp_path: Path, height: float) -> None:
    # wheel k at its own height above flat ground; clearance averages them
    lift = height * (1.0 + 0.1 * np.arange(11))
    spec = SyntheticTrial(duration=1.0, wheels=lambda t: (-0.1 * np.arange(11) + 0.01 * t, K.wheel_radius + lift))
    m = analyze_trial(write_trial(tmp_path, spec))
    assert m.clearance == pytest.approx(float(np.mean(lift[:10])), abs=1e-9)
    assert m.success == 1.0 and m.outcome == "success"


def test_an_metrics_constant_current_over_known_time(tmp_path: Path) -> None:
    current = np.array([0.2, -0.5, 0.3, 0.1, 0.0, -0.2, 0.4, 0.1, 0.3, 1.5])  # joint 10 is the largest
    volts = 12.0
    spec = SyntheticTrial(duration=3.0, current=lambda t: current, voltage=lambda t: np.full(10, volts))
    a = load_trial(write_trial(tmp_path, spec))
    m = a.metrics
    # joint 10 lifts the active wheel and is excluded from torque and total current (S3.1.3-S3.1.4)
    assert m.max_torque == pytest.approx(K.torque_constant * np.abs(current[:9]).max())
    assert m.max_total_current == pytest.approx(np.abs(current[:9]).sum())
    # energy counts every pitch motor, |I| V over the frames' duration (S4.2)
    expected = np.abs(current).sum() * volts * a.frames.n * a.frames.dt
    assert m.energy == pytest.approx(expected, rel=1e-9)
    assert m.energy == pytest.approx(np.abs(current).sum() * volts * m.span, rel=0.05)


def test_an_metrics_unread_voltage_uses_the_supply_voltage(tmp_path: Path) -> None:
    spec = SyntheticTrial(duration=1.0, current=lambda t: np.full(10, 0.5), voltage=lambda t: np.full(10, np.nan))
    a = load_trial(write_trial(tmp_path, spec))
    assert a.metrics.energy == pytest.approx(10 * 0.5 * K.supply_voltage * a.frames.n * a.frames.dt)


def test_an_metrics_stalls_from_overload_bits(tmp_path: Path) -> None:
    def errors(t: float) -> np.ndarray:
        e = np.zeros(10, dtype=np.uint8)
        if 0.3 <= t < 0.6 or t >= 0.8:
            e[2] = 1 << 5  # overload, Hardware Error Status addr 70 bit 5
        return e

    spec = SyntheticTrial(duration=1.0, hardware_error=errors, stalls=7)
    m = analyze_trial(write_trial(tmp_path, spec))
    assert m.stall_events == 2
    assert m.stalls == 7  # result.json is authoritative


def test_an_metrics_without_tracking_are_nan_with_a_note(tmp_path: Path) -> None:
    spec = SyntheticTrial(duration=1.0, current=lambda t: np.full(10, 0.5), omit=("/wheel_tracking",))
    m = analyze_trial(write_trial(tmp_path, spec))
    assert math.isnan(m.clearance) and math.isnan(m.propulsion)
    assert "wheel_tracking" in m.notes
    assert m.max_total_current == pytest.approx(4.5)


def test_an_metrics_bag_without_result_json(tmp_path: Path) -> None:
    spec = SyntheticTrial(duration=1.0, write_result=False, controller="P+BC(A)", case="iv")
    d = write_trial(tmp_path, spec)
    m = analyze_trial(d / "bag")
    assert math.isnan(m.success)
    assert m.controller == "P+BC(A)" and m.case == "iv"  # from /trial_status
    assert "result.json missing" in m.notes
