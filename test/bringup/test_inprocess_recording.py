"""The in-process runner's recording: it never changes the trajectory, and builds nothing for an unrecorded trial."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from snake_bringup.inprocess import InProcessTrial, TrialSpec
from snake_core.config import load_config
from snake_ros import cdrpack


def _run(tmp: Path, record: bool) -> InProcessTrial:
    trial = InProcessTrial(TrialSpec("P+HC", "ii", 5, tmp, max_duration=4.0, record=record), load_config())
    trial.run()
    return trial


def test_a_recorded_trial_moves_bitwise_as_an_unrecorded_one(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    recorded = _run(tmp_path / "rec", True)
    assert sum(recorded.rec.counts.values()) > 1000

    def refuse(*_args: object) -> bytes:
        raise AssertionError("an unrecorded trial encoded a message")

    for name in ("motor_states", "motor_command", "contact_forces", "imu", "link_pitches", "wheel_tracking"):
        monkeypatch.setattr(cdrpack, name, refuse)
    monkeypatch.setattr(cdrpack, "controller_status", refuse)
    monkeypatch.setattr(cdrpack, "trial_status", refuse)
    monkeypatch.setattr(cdrpack, "clock", refuse)
    bare = _run(tmp_path / "bare", False)
    assert not bare.rec.counts
    a, b = recorded.twin.data, bare.twin.data
    assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.qvel, b.qvel) and a.time == b.time
    ra, rb = recorded.result, bare.result
    assert ra is not None and rb is not None
    assert (ra.outcome, ra.reason, ra.duration, ra.distance) == (rb.outcome, rb.reason, rb.duration, rb.distance)
