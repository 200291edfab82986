"""The bridge node process against the emulated Arduino board over real rclpy/Fast DDS and real pyserial on a pty."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from snake_core.config import load_config
from snake_core.kinematics import link_pitches_from_imu
from snake_hw.emulators.host import hosted_board
from snake_msgs.msg import MotorStates

pytestmark = pytest.mark.ros

CFG = load_config()
FITS = CFG.fsr_calibration.fits


@pytest.fixture
def board(tmp_path: Path):
    # in a process of its own: as a thread of this test process the board starved with it under load
    with hosted_board(tmp_path / "ttyACM", CFG) as board:
        yield board


def _board_status(listener, since: float):
    return listener.statuses("fsr_imu_bridge: board", since)


def _values(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_forces_imu_pitches_rate_faults_and_replug(listener, start_node, board, config_copy) -> None:
    board.set_load(3, 4.0)  # wheel 2 left
    board.set_load(4, 2.0)  # wheel 2 right
    board.set_load(20, 30.0)  # beyond 20 N: clamped
    phi_imu = math.radians(170.0)
    board.set_imu_pitch(phi_imu)
    start_node(
        "fsr_imu_bridge_node", {"port": str(board.path), "config_dir": str(config_copy), "diagnostics_period": "0.5"}
    )
    assert listener.wait_for(lambda: listener.get("/contact_forces"), 15.0), "no /contact_forces"
    t0 = time.monotonic()
    time.sleep(1.5)
    msgs = listener.get("/contact_forces", t0)
    rate = (len(msgs) - 1) / (msgs[-1].board_time - msgs[0].board_time)
    assert 18.0 < rate < 28.0, f"/contact_forces at {rate:.1f} Hz, the board sends 23 Hz"
    m = msgs[-1]
    assert len(m.force) == 10
    assert m.force_left[1] == pytest.approx(4.0, rel=0.02) and m.force_right[1] == pytest.approx(2.0, rel=0.02)
    assert m.force[1] == pytest.approx(6.0, rel=0.02)
    assert m.force_right[9] == pytest.approx(20.0) and m.force[0] == 0.0
    assert m.contact[1] and not m.contact[0]
    imu = listener.get("/imu")[-1]
    q = imu.orientation
    from snake_core.kinematics import imu_pitch_from_quaternion

    assert imu_pitch_from_quaternion(q.w, q.x, q.y, q.z) == pytest.approx(phi_imu, abs=1e-3)
    assert not listener.get("/link_pitches"), "link pitches published before any joint angle was known"

    # S1.2 with the joint angles of the latest /motor_states
    theta = [0.1 * (j % 3) - 0.05 for j in range(10)]
    names = [f"pitch_{j}" for j in range(1, 11)] + [f"yaw_{j}" for j in range(1, 10)]
    listener.states_pub.publish(
        MotorStates(name=names, valid=[True] * 19, position=theta + [0.0] * 9, id=list(range(1, 20)))
    )
    pitches = listener.wait_for(lambda: listener.get("/link_pitches"), 3.0)
    assert pitches
    expected = link_pitches_from_imu(phi_imu, theta, CFG.robot.imu.offset)
    np.testing.assert_allclose(pitches[-1].pitch, expected, atol=1e-3)

    # faults, each on /diagnostics within a line period of the line that carried it
    period = 1.0 / 23.0
    for inject, key, amount in (
        (lambda: setattr(board, "garbage_next", b"\x00\xffnoise"), "corrupt_lines", 1),
        (lambda: setattr(board, "cut_next", True), "corrupt_lines", 1),
        (lambda: setattr(board, "bad_checksum_next", True), "corrupt_lines", 1),
        (lambda: setattr(board, "skip_next", 3), "dropped_lines", 3),
    ):
        before = int(_values(listener.wait_for(lambda: _board_status(listener, 0), 3.0)[-1])[key])
        t = time.monotonic()
        inject()
        got = listener.wait_for(
            lambda t=t, key=key, n=before + amount: [
                s for s in _board_status(listener, t) if int(_values(s)[key]) >= n
            ],
            3.0,
        )
        assert got, f"{key} did not grow after the fault"
        assert got[0].level == b"\x01", got[0].message
        # the report came with the next good line, well before the 0.5 s periodic one
        assert time.monotonic() - t < 0.5 + 4 * period
    assert listener.get("/contact_forces", time.monotonic() - 0.3), "the bridge stopped publishing after garbage"

    t = time.monotonic()
    board.pull_cable()
    down = listener.wait_for(lambda: [s for s in _board_status(listener, t) if s.level == b"\x02"], 3.0)
    assert down, "pulled cable not reported"
    board.plug_cable()
    t = time.monotonic()
    assert listener.wait_for(lambda: listener.get("/contact_forces", t), 5.0), "no forces after replug"
    st = listener.wait_for(lambda: [s for s in _board_status(listener, t) if int(_values(s)["reopens"]) >= 1], 3.0)
    assert st
