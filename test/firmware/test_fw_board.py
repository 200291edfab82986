"""The firmware's ELF on simavr against the real bridge node: known inputs -> S1.4 forces and S1.2 pitches."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snake_core.config import load_config
from snake_core.fsr import force_from_voltage, voltage_from_force
from snake_core.kinematics import imu_pitch_from_quaternion, link_pitches_from_imu, quaternion_from_imu_pitch
from snake_hw.bridge.protocol import parse_message
from snake_msgs.msg import MotorStates

pytestmark = pytest.mark.ros

CFG = load_config()
FSR = CFG.sensors.fsr
FITS = CFG.fsr_calibration.fits
# docs/hardware.md "Sensor board wiring": FSR 1..16 on ADS1015 (2 mV), FSR 17..20 on the Mega (3.3 V / 1024)
LSB = [0.002] * 16 + [3.3 / 1024] * 4
SLACK = 0.0006  # V: the harness's 1 mV steps into simavr's ADC and the line's 0.1 mV digits
PITCH_NAMES = [f"pitch_{j}" for j in range(1, 11)]


def known_inputs() -> tuple[list[float], float, tuple[float, float, float, float]]:
    forces = [0.4 + 0.95 * k for k in range(20)]  # 0.4 .. 18.45 N, every channel loaded differently
    volts = [voltage_from_force(f, k, b, FSR.v_ref, FSR.r_m) for f, (k, b) in zip(forces, FITS, strict=True)]
    phi = math.radians(170.0)
    return volts, phi, quaternion_from_imu_pitch(phi)


def force_bounds(i: int, v: float) -> tuple[float, float]:
    """The S1.4 force of channel i for any reading within its ADC quantisation of v."""
    k, b = FITS[i]
    dv = LSB[i] + SLACK
    return (
        force_from_voltage(max(v - dv, 0.0), k, b, FSR.v_ref, FSR.r_m, FSR.max_force),
        force_from_voltage(v + dv, k, b, FSR.v_ref, FSR.r_m, FSR.max_force),
    )


def board_values(listener, since: float = 0.0) -> dict[str, str]:
    st = listener.statuses("fsr_imu_bridge: board", since)
    return {kv.key: kv.value for kv in st[-1].values} if st else {}


def test_known_voltages_and_quaternion_give_s14_forces_and_s12_pitches_at_23_hz(
    listener, start_node, simboard, config_copy
) -> None:
    volts, phi, q = known_inputs()
    board = simboard(pre=["vall " + " ".join(f"{v:.6f}" for v in volts), "q " + " ".join(f"{c:.6f}" for c in q)])
    start_node(
        "fsr_imu_bridge_node", {"port": str(board.path), "config_dir": str(config_copy), "diagnostics_period": "0.5"}
    )
    assert listener.wait_for(lambda: len(listener.get("/contact_forces")) > 5, 30.0), "no /contact_forces"
    theta = [0.08 * ((j % 4) - 1.5) for j in range(10)]
    listener.states_pub.publish(
        MotorStates(name=PITCH_NAMES, valid=[True] * 10, position=theta, id=list(range(1, 20, 2)))
    )
    assert listener.wait_for(lambda: listener.get("/link_pitches"), 10.0), "no /link_pitches"

    # 4 s of simulated time after the bridge's $RATE,23 restarted the board's schedule
    def since_rate() -> list[float]:
        log = board.lines()
        acks = [n for n, (_, line) in enumerate(log) if line.startswith("$ACK,RATE,23")]
        return [t for t, line in log[acks[-1] + 1 :] if line.startswith("$SNK")] if acks else []

    assert listener.wait_for(lambda: len(since_rate()) > 92, 60.0), "the board never acknowledged $RATE,23"

    msgs = listener.get("/contact_forces")
    m = msgs[-1]
    left, right = np.array(m.force_left), np.array(m.force_right)
    for i, v in enumerate(volts):
        got = left[i // 2] if i % 2 == 0 else right[i // 2]
        lo, hi = force_bounds(i, v)
        assert lo - 1e-9 <= got <= hi + 1e-9, f"FSR {i + 1}: {got:.4f} N, S1.4 of {v:.4f} V gives {lo:.4f}..{hi:.4f}"
    np.testing.assert_allclose(m.force, left + right, rtol=1e-12)

    imu = listener.get("/imu")[-1].orientation
    assert imu_pitch_from_quaternion(imu.w, imu.x, imu.y, imu.z) == pytest.approx(phi, abs=2e-4)  # 1/16384 steps
    pitches = listener.get("/link_pitches")[-1]
    np.testing.assert_allclose(pitches.pitch, link_pitches_from_imu(phi, theta, CFG.robot.imu.offset), atol=3e-4)

    # 23 Hz on the board's clock (what the bridge publishes) and on simavr's cycle counter (the harness log)
    stamps = np.array([x.board_time for x in msgs])
    assert (len(stamps) - 1) / (stamps[-1] - stamps[0]) == pytest.approx(23.0, rel=0.02)
    seq = np.array([x.sequence for x in msgs])
    assert np.all(np.diff(seq) == 1), "the bridge missed lines"
    sim = np.array(since_rate()[1:])  # the first slot after the restart is 1 ms away
    periods = np.diff(sim)
    assert len(periods) > 60
    assert np.mean(periods) == pytest.approx(1 / 23.0, rel=0.002)
    assert np.all(np.abs(periods - 1 / 23.0) < 0.02 / 23.0), f"period {periods.min():.5f}..{periods.max():.5f} s"

    seen = len(msgs)
    assert listener.wait_for(lambda: int(board_values(listener).get("good_lines", "0")) >= seen, 20.0)
    values = board_values(listener)
    assert values["corrupt_lines"] == "0" and values["dropped_lines"] == "0", values["last_error"]
    sensors = listener.statuses("fsr_imu_bridge: sensors")[-1]
    assert sensors.level == sensors.OK, sensors.message
    info = {kv.key: kv.value for kv in sensors.values}
    assert info.get("board_fw") == "1.0" and info.get("board_rate") == "23", info


@pytest.mark.slow
@pytest.mark.timeout(900)  # ~20 s of CPU (simavr ~15 s, the bridge the rest); a loaded machine stretches it
def test_10000_lines_at_23_hz_without_a_checksum_error(listener, start_node, simboard, config_copy) -> None:
    """10,000 lines (435 s of simulated time, run as fast as simavr goes) through the real bridge: no corrupt
    or dropped line, and every one of them on the 23 Hz schedule of simulated time."""
    volts, _, q = known_inputs()
    board = simboard(pre=["vall " + " ".join(f"{v:.6f}" for v in volts), "q " + " ".join(f"{c:.6f}" for c in q)])
    start_node(
        "fsr_imu_bridge_node", {"port": str(board.path), "config_dir": str(config_copy), "diagnostics_period": "1.0"}
    )

    def good() -> int:
        return int(board_values(listener).get("good_lines", "0"))

    assert listener.wait_for(lambda: good() >= 10_000, 800.0), f"only {good()} good lines"
    values = board_values(listener)
    assert values["corrupt_lines"] == "0", values["last_error"]
    assert values["dropped_lines"] == "0" and values["overlong_runs"] == "0", values
    board.stop()  # the log is whole once the harness has exited
    log = board.lines()
    acks = [n for n, (_, line) in enumerate(log) if line.startswith("$ACK,RATE,23")]
    assert acks, "the board never acknowledged $RATE,23"
    # after the ACK, a line or two may still leave on the old schedule: the command reaches the board at
    # a moment of simulated time set by the host's speed, possibly while a line waits in the UART buffer
    sim = np.array([t for t, line in log[acks[0] + 3 :] if line.startswith("$SNK")])
    assert len(sim) > 9_900
    periods = np.diff(sim)
    assert np.mean(periods) == pytest.approx(1 / 23.0, rel=0.001)
    assert np.all(np.abs(periods - 1 / 23.0) < 0.02 / 23.0), f"period {periods.min():.5f}..{periods.max():.5f} s"
    for _, line in log:  # the harness's copy of every byte the UART sent: each line checks
        parse_message(line.encode())


def test_a_board_reset_gets_the_bridge_greeting_again(listener, start_node, simboard, config_copy) -> None:
    """A Mega resets when its port opens (DTR): the bridge answers the "$INF,boot" banner with $RATE again."""
    hw = config_copy / "hardware.yaml"
    hw.write_text(hw.read_text().replace("  rate: 23 Hz\n", "  rate: 30 Hz\n"))
    board = simboard(pre=["q 1 0 0 0"])
    start_node("fsr_imu_bridge_node", {"port": str(board.path), "config_dir": str(config_copy)})

    def acks() -> list[float]:
        return [t for t, line in board.lines() if line.startswith("$ACK,RATE,30")]

    assert listener.wait_for(acks, 30.0), "no $ACK,RATE,30"
    assert listener.wait_for(lambda: len(listener.get("/contact_forces")) > 10, 30.0)
    board.event("reset")
    assert listener.wait_for(lambda: len(acks()) >= 2, 30.0), "the bridge did not greet the restarted board"
    reset_at = acks()[-1]
    assert listener.wait_for(
        lambda: sum(1 for t, line in board.lines() if t > reset_at and line.startswith("$SNK")) > 40, 30.0
    )
    after = np.array([t for t, line in board.lines() if t > reset_at and line.startswith("$SNK")][1:])
    assert np.mean(np.diff(after)) == pytest.approx(1 / 30.0, rel=0.01)
    boots = [line for _, line in board.lines() if "$INF,boot" in line]
    assert len(boots) == 2
    # a reset that lands mid-line cuts that line (the banner follows its start): at most that one is corrupt
    cut = 0 if boots[1].startswith("$INF,boot") else 1
    values = board_values(listener)
    assert int(values["corrupt_lines"]) <= cut, values["last_error"]
