"""A twin trial's bag alone replays the robot in 3-D: robot_description, /joint_states, /tf, /tf_static, markers."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from urdf_parser_py.urdf import URDF

from snake_core.config import load_config
from snake_core.robot_state import RobotStateError, TfBuffer
from snake_core.urdf import WORLD_FRAME, Transform, robot_urdf

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SNAKE = str(Path(sys.executable).with_name("snake"))
# The stock Jazzy tf2_msgs/msg/TFMessage type hash: ours, built into the venv, must be the same type.
STOCK_TFMESSAGE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
TOL = 1e-3  # m; the joint readings are quantised to 2 pi / 4096 rad, so exact agreement is not expected


def _stamp(header: Any) -> float:
    return float(header.stamp.sec) + float(header.stamp.nanosec) * 1e-9


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[Any]]:
    from rosbags.highlevel import AnyReader

    from snake_analysis.bag import snake_typestore

    out = tmp_path_factory.mktemp("trial")
    run = subprocess.run(
        [SNAKE, "trial", "--controller", "P+HC", "--case", "i", "--out", str(out), "--max-duration", "3"],
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
        env=dict(os.environ),
    )
    assert run.returncode == 0, run.stdout + run.stderr
    messages: dict[str, list[Any]] = {}
    with AnyReader([out / "p-hc_i_s0000" / "bag"], default_typestore=snake_typestore()) as reader:
        for conn, _t, raw in reader.messages():
            messages.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
        messages["_types"] = [(c.topic, c.msgtype) for c in reader.connections]
    return messages


def test_bag_holds_the_robot_description_joint_states_tf_and_markers(bag: dict[str, list[Any]]) -> None:
    types = dict(bag["_types"])
    assert types["/joint_states"] == "sensor_msgs/msg/JointState"
    assert types["/tf"] == types["/tf_static"] == "tf2_msgs/msg/TFMessage"
    assert types["/robot_description"] == "std_msgs/msg/String"
    assert types["/markers"] == types["/markers/terrain"] == "visualization_msgs/msg/MarkerArray"
    (description,) = bag["/robot_description"]
    config = load_config()
    assert description.data == robot_urdf(config)
    assert URDF.from_xml_string(description.data).get_root() == "base_link"
    static = {t.child_frame_id: t.header.frame_id for m in bag["/tf_static"] for t in m.transforms}
    assert static["trackway"] == WORLD_FRAME and static["imu_link"] == "link_10" and static["tail_wheel"] == "link_10"
    dynamic = {t.child_frame_id: t.header.frame_id for m in bag["/tf"] for t in m.transforms}
    assert dynamic["base_link"] == "trackway"
    assert {f"link_{k}" for k in range(1, 11)} <= set(dynamic)
    assert dynamic["wheel_1"] == "link_0" and dynamic["wheel_10"] == "link_9"  # on their arms (S1.4)
    (terrain,) = bag["/markers/terrain"]
    line = terrain.markers[0]
    assert line.header.frame_id == "trackway" and len(line.points) == len(bag["/terrain"][0].x)
    forces = [m for m in bag["/markers"] if m.markers and m.markers[0].ns == "contact_force"]
    assert forces and all(len(m.markers) == 10 for m in forces)
    assert [mk.header.frame_id for mk in forces[-1].markers] == [f"wheel_{k}" for k in range(1, 11)]
    phases = [m.markers[0].text for m in bag["/markers"] if m.markers and m.markers[0].ns == "trial_phase"]
    assert any("running" in p for p in phases) and "ended" in phases[-1]


def test_joint_states_are_the_motor_readings_in_rep103_signs(bag: dict[str, list[Any]]) -> None:
    config = load_config()
    states = {_stamp(m.header): m for m in bag["/motor_states"]}
    joints = bag["/joint_states"]
    assert len(joints) > 50
    matched = 0
    for js in joints:
        assert list(js.name) == list(config.robot.pitch_names)
        ms = states.get(_stamp(js.header))
        if ms is None:
            continue
        matched += 1
        n = len(js.name)
        assert list(ms.name[:n]) == list(js.name)
        # theta_j about +y is REP 103's positive rotation: the same number; effort = k_tau * I
        assert np.array_equal(js.position, ms.position[:n])
        assert np.array_equal(js.velocity, ms.velocity[:n])
        assert np.allclose(js.effort, config.motors.torque_constant * np.asarray(ms.current[:n]), atol=1e-12)
    assert matched > 0.9 * len(joints)


def test_tf_from_the_bag_gives_the_twins_wheel_centres(bag: dict[str, list[Any]]) -> None:
    buffer = TfBuffer()
    for topic, static in (("/tf_static", True), ("/tf", False)):
        for m in bag[topic]:
            for t in m.transforms:
                tr, q = t.transform.translation, t.transform.rotation
                transform = Transform(t.header.frame_id, t.child_frame_id, (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w))
                buffer.add(_stamp(t.header), [transform], static=static)
    errors = []
    for track in bag["/wheel_tracking"]:
        t = _stamp(track.header)
        try:
            frames = [buffer.lookup(WORLD_FRAME, name, t) for name in track.name]
        except RobotStateError:
            continue  # before the first or after the last joint state: tf2 does not extrapolate either
        errors.append(
            [
                np.hypot(p.translation[0] - x, p.translation[2] - z)
                for p, x, z in zip(frames, track.x, track.z, strict=True)
            ]
            + [max(abs(p.translation[1]) for p in frames)]
        )
    e = np.array(errors)
    assert len(e) > 0.8 * len(bag["/wheel_tracking"]), "most tracking samples lie inside the TF span"
    passive, active, off_plane = e[:, :10].max(), e[:, 10].max(), e[:, 11].max()
    print(f"TF vs twin ground truth over {len(e)} samples: wheels 1-10 max {passive * 1e3:.3f} mm, "
          f"active wheel max {active * 1e3:.3f} mm, mean {e[:, :11].mean() * 1e3:.3f} mm")  # fmt: skip
    assert passive < TOL and active < TOL and off_plane < 1e-9
    # every tracking sample inside the span of the base transforms got its own (none lost on the way;
    # the robot state node trails its inputs, so the bag may close before the last few are out)
    bases = {_stamp(t.header) for m in bag["/tf"] for t in m.transforms if t.child_frame_id == "base_link"}
    joints = [_stamp(m.header) for m in bag["/joint_states"]]
    inside = [_stamp(m.header) for m in bag["/wheel_tracking"] if joints[0] <= _stamp(m.header) <= max(bases)]
    assert set(inside) <= bases


def test_our_tf2_msgs_is_the_stock_type() -> None:
    import json

    share = Path(sys.executable).parents[1] / "share" / "tf2_msgs" / "msg" / "TFMessage.json"
    hashes = json.loads(share.read_text())["type_hashes"]
    assert hashes[0]["type_name"] == "tf2_msgs/msg/TFMessage"
    assert hashes[0]["hash_string"] == STOCK_TFMESSAGE_HASH
