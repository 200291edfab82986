"""In-process twin trials (no DDS) leave the same kind of bag and result as a trial through ROS."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from snake_bringup.inprocess import TOPIC_TYPES, TrialSpec, run_trial
from snake_core.config import SnakeConfig, load_config


@pytest.fixture(scope="module")
def config() -> SnakeConfig:
    return load_config()


def test_a_short_trial_leaves_a_bag_and_a_result(tmp_path: Path, config: SnakeConfig) -> None:
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    from snake_analysis.bag import snake_typestore

    result = run_trial(TrialSpec("P+HC", "ii", 3, tmp_path, max_duration=4.0), config)
    trial = tmp_path / "p-hc_ii_s0003"
    on_disk = json.loads((trial / "result.json").read_text())
    assert on_disk["outcome"] == result.outcome == "failure"
    assert on_disk["reason"] == "maximum trial duration reached"
    assert on_disk["seed"] == 3 and on_disk["case"] == "ii" and on_disk["config_digest"] == config.digest()
    assert result.duration == pytest.approx(4.0, abs=0.11)
    stamps: dict[str, list[float]] = {}
    with AnyReader([trial / "bag"], default_typestore=snake_typestore()) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == TOPIC_TYPES
        for conn, _t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic in ("/robot_description", "/tf", "/tf_static", "/markers", "/markers/terrain"):
                stamps.setdefault(conn.topic, []).append(_t * 1e-9)  # no header of their own
                continue
            stamp = msg.clock if conn.topic == "/clock" else msg.header.stamp
            stamps.setdefault(conn.topic, []).append(stamp.sec + stamp.nanosec * 1e-9)
    for topic, rate in {
        "/motor_states": 31,
        "/contact_forces": 23,
        "/wheel_tracking": 60,
        "/motor_commands": 100,
        "/controller_status": 100,
        "/clock": 100,
        "/diagnostics": 1,
        "/joint_states": 31,
        "/markers": 20 + 10,  # the force markers at the marker rate and the phase text at the status rate
    }.items():
        s = np.array(stamps[topic])
        assert (s.size - 1) / (s[-1] - s[0]) == pytest.approx(rate, rel=0.03), topic
    # the robot state (snake_ros.robot_state), as the ROS graph records it: robot_description and the
    # static frames once, a link transform per joint state, and a base transform per tracking sample
    assert len(stamps["/robot_description"]) == len(stamps["/tf_static"]) == len(stamps["/markers/terrain"]) == 1
    assert len(stamps["/tf"]) >= len(stamps["/joint_states"]) + 0.9 * len(stamps["/wheel_tracking"])
    with (trial / "bag" / "bag_0.mcap").open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert sum(1 for _ in reader.iter_messages()) == sum(len(v) for v in stamps.values())
    trial_meta = next(v for v in meta.values() if "controller" in v)
    assert trial_meta["controller"] == "P+HC" and trial_meta["seed"] == "3"


def test_same_seed_same_trial(tmp_path: Path, config: SnakeConfig) -> None:
    a = run_trial(TrialSpec("P", "v", 1, tmp_path / "a", max_duration=2.0, record=False), config)
    b = run_trial(TrialSpec("P", "v", 1, tmp_path / "b", max_duration=2.0, record=False), config)
    c = run_trial(TrialSpec("P", "v", 2, tmp_path / "c", max_duration=2.0, record=False), config)
    assert a.distance == b.distance and a.initial_shape == b.initial_shape
    assert c.initial_shape != a.initial_shape  # the seed moves the placement and the sensor noise
