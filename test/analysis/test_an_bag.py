"""Reading synthetic MCAP bags into arrays and aligning them on the 60 Hz timeline."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from snake_analysis.bag import BagError, read_bag
from snake_analysis.synth import SyntheticTrial, write_bag, write_trial
from snake_analysis.timeline import FRAME_RATE, align


def test_an_bag_arrays_per_topic(tmp_path: Path) -> None:
    spec = SyntheticTrial(duration=1.0, current=lambda t: np.arange(10) * 0.1 + t)
    bag = read_bag(write_trial(tmp_path, spec) / "bag")
    assert bag.motors is not None and bag.forces is not None and bag.tracking is not None
    assert bag.motors.current.shape == (bag.motors.t.size, 10)
    assert bag.motors.t.size == int(spec.duration * spec.rates["/motor_states"]) + 1
    np.testing.assert_allclose(bag.motors.current[:, 3], 0.3 + bag.motors.t)
    assert bag.tracking.x.shape[1] == 10
    np.testing.assert_allclose(bag.tracking.x[0], -0.1 * np.arange(10))
    assert bag.terrain is not None and bag.terrain.case_name == spec.case
    assert bag.status is not None and bag.status.controller == spec.controller
    assert bag.notes == []


def test_an_bag_a_field_shorter_than_the_names_reads_nan(tmp_path: Path) -> None:
    """A driver that fills only some fields (no current read): NaN where a value is missing, no exception."""
    spec = SyntheticTrial(duration=1.0, current=lambda t: np.zeros(0), position=lambda t: np.full(4, 0.25))
    bag = read_bag(write_trial(tmp_path, spec) / "bag")
    assert bag.motors is not None
    assert np.isnan(bag.motors.current).all()
    np.testing.assert_allclose(bag.motors.position[:, :4], 0.25)
    assert np.isnan(bag.motors.position[:, 4:]).all()
    np.testing.assert_allclose(bag.motors.voltage, 14.0)


def test_an_bag_alignment_is_linear_interpolation_at_60hz(tmp_path: Path) -> None:
    spec = SyntheticTrial(duration=1.5, current=lambda t: np.full(10, 2.0 * t - 1.0))
    frames = align(read_bag(write_trial(tmp_path, spec) / "bag"))
    np.testing.assert_allclose(np.diff(frames.t), 1.0 / FRAME_RATE)
    # a linear signal sampled at 31 Hz interpolates exactly onto the frames
    np.testing.assert_allclose(frames.current[:, 0], 2.0 * frames.t - 1.0, atol=1e-9)
    # the frames cover the RUNNING phase only (the last status says ENDED)
    assert frames.t[-1] <= spec.duration - 0.1 + 1e-9


def test_an_bag_missing_topics_are_noted(tmp_path: Path) -> None:
    spec = SyntheticTrial(duration=1.0, omit=("/wheel_tracking", "/link_pitches"))
    bag = read_bag(write_trial(tmp_path, spec) / "bag")
    assert bag.tracking is None and bag.pitches is None
    assert any("/wheel_tracking" in n for n in bag.notes)
    frames = align(bag)
    assert not frames.has["tracking"] and np.isnan(frames.wheel_x).all()


def test_an_bag_truncated_file_names_the_bag(tmp_path: Path) -> None:
    bag_dir = tmp_path / "bag"
    write_bag(bag_dir, SyntheticTrial(duration=1.0))
    mcap = next(bag_dir.glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    with pytest.raises(BagError) as info:
        read_bag(bag_dir)
    assert str(bag_dir) in str(info.value)


def test_an_bag_not_a_bag(tmp_path: Path) -> None:
    with pytest.raises(BagError, match=r"metadata\.yaml"):
        read_bag(tmp_path)


def test_an_bag_written_by_the_recorder_reads_back(tmp_path: Path) -> None:
    """The suite's own BagWriter (snake_bringup.recording) writes bags the analysis reads."""
    from rosbags.rosbag2 import Reader

    from snake_bringup.recording import bagwriter

    src = tmp_path / "src"
    write_bag(src, SyntheticTrial(duration=1.0, current=lambda t: np.full(10, 0.5)))
    dst = tmp_path / "trial" / "bag"
    with Reader(src) as reader, bagwriter.BagWriter(dst) as writer:
        for conn in reader.connections:
            writer.add_topic(conn.topic, conn.msgtype)
        for conn, ts, raw in reader.messages():
            writer.write(conn.topic, bytes(raw), ts)
    bag = read_bag(dst)
    assert bag.motors is not None
    np.testing.assert_allclose(bag.motors.current, 0.5)
    assert bag.tracking is not None and bag.terrain is not None
