"""snake_ros.cdrpack: every recorded type's bytes deserialise to the message rclpy's serialize_message produces.

CdrTrimmer.size reads the bytes with rosbags' strict deserialiser (the analysis's), so each check also
proves that reader takes them to their exact end.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from snake_bringup.recording.cdr import CdrTrimmer
from snake_core.config import load_config
from snake_core.signals import JointCommand, LinkPitchEstimate, MotorReadings
from snake_hw.twin.twin import Twin
from snake_ros import cdrpack, msgconv

TYPES = {
    "MotorStates": "snake_msgs/msg/MotorStates",
    "MotorCommand": "snake_msgs/msg/MotorCommand",
    "ContactForces": "snake_msgs/msg/ContactForces",
    "Imu": "sensor_msgs/msg/Imu",
    "LinkPitches": "snake_msgs/msg/LinkPitches",
    "WheelTracking": "snake_msgs/msg/WheelTracking",
    "ControllerStatus": "snake_msgs/msg/ControllerStatus",
    "TrialStatus": "snake_msgs/msg/TrialStatus",
    "Clock": "rosgraph_msgs/msg/Clock",
}


@dataclass
class _Tick:
    t: float
    state: int
    reason: str
    elapsed: float
    ticks: int
    compute_time: float
    motor_state_age: float
    contact_age: float
    imu_age: float
    values: dict[str, float] = field(default_factory=dict)


@dataclass
class _Status:
    phase: int
    outcome: str
    reason: str
    elapsed: float
    distance: float
    stalls: int


def _same(ours: bytes, msg: Any, type_name: str) -> None:
    theirs = serialize_message(msg)
    cls = type(msg)
    assert deserialize_message(ours, cls) == deserialize_message(theirs, cls)
    assert CdrTrimmer().size(type_name, ours) == len(ours)
    # as long as the message rclpy writes, without the padding it may leave after it; the alignment
    # padding inside differs (rclpy leaves what was in its buffer, these encoders write zeros)
    assert len(ours) == CdrTrimmer().size(type_name, theirs)


@pytest.fixture(scope="module")
def readings() -> dict[str, list[Any]]:
    """Two seconds of a real twin's records: every stream the in-process runner records."""
    twin = Twin(load_config(), "iii", seed=3)
    twin.settle()
    out: dict[str, list[Any]] = {"motors": [], "contacts": [], "imu": [], "pitches": [], "tracks": []}
    for _ in range(200):
        twin.step(0.01)
        r = twin.read()
        out["motors"] += r.motors
        out["contacts"] += r.contacts
        out["imu"] += r.imu
        out["pitches"] += r.link_pitches
        out["tracks"] += r.tracks
    assert all(out.values())
    return out


CASES: list[tuple[str, str, Callable[[Any], bytes], Callable[[Any], Any]]] = [
    ("motors", "MotorStates", cdrpack.motor_states, msgconv.motor_states_to_msg),
    ("contacts", "ContactForces", cdrpack.contact_forces, msgconv.contact_to_msg),
    ("imu", "Imu", cdrpack.imu, msgconv.imu_to_msg),
    ("pitches", "LinkPitches", cdrpack.link_pitches, msgconv.link_pitches_to_msg),
    ("tracks", "WheelTracking", cdrpack.wheel_tracking, msgconv.tracking_to_msg),
]


@pytest.mark.parametrize(("stream", "kind", "pack", "to_msg"), CASES, ids=[c[1] for c in CASES])
def test_twin_records_pack_like_rclpy(
    readings: dict[str, list[Any]], stream: str, kind: str, pack: Callable[[Any], bytes], to_msg: Callable[[Any], Any]
) -> None:
    for record in readings[stream][:: max(1, len(readings[stream]) // 40)]:
        _same(pack(record), to_msg(record), TYPES[kind])


def test_commands_of_every_shape_pack_like_rclpy() -> None:
    names = ("pitch_1", "pitch_10", "active_wheel", "yaw_3")
    for n in range(len(names) + 1):  # none (the empty hold command) to all, odd name lengths
        c = JointCommand(1.23456789, names[:n], np.array([3, 1, 0, 3][:n], dtype=np.uint8), np.linspace(-1, 1, n))
        _same(cdrpack.motor_command(c), msgconv.command_to_msg(c), TYPES["MotorCommand"])


def test_empty_and_odd_records_pack_like_rclpy() -> None:
    for k in (0, 1, 3):
        m = MotorReadings(
            stamp=-0.5 + k,
            name=tuple(f"j{'x' * i}" for i in range(k)),
            id=tuple(range(1, k + 1)),
            valid=np.ones(k, dtype=bool),
            position=np.full(k, -1e-300),  # NaN would pack too, but NaN != NaN in the comparison
            velocity=np.arange(k, dtype=float),
            current=-np.arange(k, dtype=float),
            effort=np.zeros(k),
            operating_mode=np.full(k, 3, dtype=np.uint8),
            torque_enabled=np.zeros(k, dtype=bool),
            hardware_error=np.full(k, 32, dtype=np.uint8),
            alert=np.ones(k, dtype=bool),
            temperature=np.full(k, 35.5),
            voltage=np.full(k, 12.1),
        )
        packed, msg = cdrpack.motor_states(m), msgconv.motor_states_to_msg(m)
        assert deserialize_message(packed, type(msg)).name == msg.name
        _same(packed, msg, TYPES["MotorStates"])
        p = LinkPitchEstimate(stamp=k * 0.1, imu_pitch=0.25, pitch=np.arange(k, dtype=float))
        _same(cdrpack.link_pitches(p), msgconv.link_pitches_to_msg(p), TYPES["LinkPitches"])


def test_statuses_pack_like_rclpy() -> None:
    for values in ({}, {"n": 3.0}, {"period": 2.0, "head_force_error": -0.125}):
        for reason in ("", "contact forces 0.300 s old (limit 0.25 s)", "ünïcode"):
            tick = _Tick(12.34, 2, reason, 4.5, 451, 1.2e-4, 0.002, 0.01, -1.0, values)
            _same(
                cdrpack.controller_status("P+HC", tick),
                msgconv.controller_status_to_msg("P+HC", tick),
                TYPES["ControllerStatus"],
            )
    status = _Status(3, "success", "head wheel past the finish line", 33.25, 0.512, 2)
    args = (40.01, "P+BC(A)_iii_s0003", "P+BC(A)", "iii", status)
    _same(cdrpack.trial_status(*args), msgconv.trial_status_to_msg(*args), TYPES["TrialStatus"])


def test_clock_packs_like_rclpy() -> None:
    from rosgraph_msgs.msg import Clock

    for t in (0.0, 3.01, 1234.56789, 1e-9):
        _same(cdrpack.clock(t), Clock(clock=msgconv.to_time(t)), TYPES["Clock"])


def test_robot_state_packs_like_rclpy(readings: dict[str, list[Any]]) -> None:
    # the robot state the in-process runner records: joint states and TF of every shape it produces
    from snake_ros.robot_state import RobotStateStream

    config = load_config()
    stream = RobotStateStream(config)
    names = config.robot.pitch_names
    for m in readings["motors"][::5]:
        _same(cdrpack.joint_states(m, names), msgconv.joint_states_to_msg(m, names), "sensor_msgs/msg/JointState")
        silent = MotorReadings(**{**m.__dict__, "valid": np.array([i % 3 != 0 for i in range(len(m.name))])})
        packed = cdrpack.joint_states(silent, names)
        _same(packed, msgconv.joint_states_to_msg(silent, names), "sensor_msgs/msg/JointState")
    tf = [rec for topic, rec in stream.startup(1.5) if topic == "/tf_static"]
    motors, tracks = iter(readings["motors"]), iter(readings["tracks"])
    for m, w in zip(motors, tracks, strict=False):
        tf += [p for _, p in stream.joint_angles(m.stamp, m.select(names, m.position))]
        tf += [p for _, p in stream.track(w.stamp, w.x, w.z)]
    assert len(tf) > 20
    # frame ids of every length mod 4 (and a non-ASCII one), so each pad of the cached layout is met
    from snake_core.urdf import Transform

    odd = [
        Transform("w" * n, "é" * (n % 3) + "c" * n, (float(n), -0.5, 1e-9), (0.0, 0.1, 0.2, n / 9)) for n in range(1, 9)
    ]
    tf += [type(tf[0])(2.25, odd), type(tf[0])(3.0, odd[3:5]), type(tf[0])(4.0, odd[::-1])]
    for rec in [*tf, type(tf[0])(0.0, [])]:
        _same(
            cdrpack.tf_message(rec.stamp, rec.transforms),
            msgconv.tf_to_msg(rec.stamp, rec.transforms),
            "tf2_msgs/msg/TFMessage",
        )


def test_force_markers_pack_like_rclpy(readings: dict[str, list[Any]]) -> None:
    from snake_core.signals import ContactReadings

    config = load_config()
    frames, radius = config.robot.wheel_names, config.robot.wheels.radius
    for c in readings["contacts"][::10]:
        _same(cdrpack.force_markers(c, frames, radius), msgconv.force_markers(c, frames, radius), MARKERS)
    c = readings["contacts"][0]
    odd = [np.full(len(frames), np.nan), -np.ones(len(frames)), np.arange(3, dtype=float)]  # unread, pulled, short
    for force in odd:
        r = ContactReadings(**{**c.__dict__, "force": force})
        _same(cdrpack.force_markers(r, frames, radius), msgconv.force_markers(r, frames, radius), MARKERS)
    _same(cdrpack.force_markers(c, (), radius), msgconv.force_markers(c, (), radius), MARKERS)


MARKERS = "visualization_msgs/msg/MarkerArray"


def test_phase_markers_pack_like_rclpy() -> None:
    from visualization_msgs.msg import MarkerArray

    texts = ["", "P case i: running 3.2 s", "P+BC(A) case iv: ended 61.0 s — FAILURE (stuck: no progress)", "é" * 7]
    for k, text in enumerate(texts):
        for frame in ("base_link", "b", ""):
            t = 12.3456789 * k
            ours = cdrpack.phase_marker(t, frame, text)
            _same(ours, MarkerArray(markers=[msgconv.phase_marker(t, frame, text)]), MARKERS)
    status = msgconv.phase_text("P+HC", "ii", 3, 12.34, "SUCCESS", "")
    assert status.startswith("P+HC case ii: ") and status.endswith(" 12.3 s — SUCCESS")
