"""Sensor faults on the emulated board reach /diagnostics with contract-1 codes; the bridge keeps publishing."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.ros


def sensors(listener, since: float = 0.0):
    return listener.statuses("fsr_imu_bridge: sensors", since)


def fault_of(status) -> str:
    return next((kv.value for kv in status.values if kv.key == "fault"), "")


def wait_fault(listener, code: str, since: float, timeout: float = 30.0):
    def hit():
        return [s for s in sensors(listener, since) if s.level == s.ERROR and fault_of(s) == code]

    found = listener.wait_for(hit, timeout)
    assert found, f"no ERROR {code}; last: {[(s.level, s.message) for s in sensors(listener, since)][-3:]}"
    return found[-1]


def wait_ok(listener, since: float, timeout: float = 30.0) -> None:
    assert listener.wait_for(lambda: [s for s in sensors(listener, since) if s.level == s.OK], timeout), (
        f"never OK again: {[(s.level, s.message) for s in sensors(listener, since)][-3:]}"
    )


def publishing(listener, since: float) -> bool:
    return len(listener.get("/contact_forces", since)) > 5


def test_imu_absent_at_boot_then_lost_mid_run_and_a_channel_stuck_at_the_rail(
    listener, start_node, simboard, config_copy
) -> None:
    import time

    board = simboard(pre=["imu off", "q 0.79335 0 -0.60876 0", "v 3 1.2"])
    start_node(
        "fsr_imu_bridge_node", {"port": str(board.path), "config_dir": str(config_copy), "diagnostics_period": "0.5"}
    )
    t0 = time.monotonic()
    st = wait_fault(listener, "imu_absent", t0)
    assert "BNO055" in st.message
    assert listener.wait_for(lambda: publishing(listener, t0), 20.0), "no forces without an IMU"
    assert not listener.get("/imu"), "an orientation was published without an IMU"

    # plugged in: the firmware finds it within its 1 s probe period
    t1 = time.monotonic()
    board.event("imu on")
    wait_ok(listener, t1)
    assert listener.wait_for(lambda: listener.get("/imu", t1), 20.0)

    # lost mid-run: three missed reads (130 ms at 23 Hz)
    t2 = time.monotonic()
    board.event("imu off")
    st = wait_fault(listener, "imu_lost", t2)
    assert "stopped answering" in st.message
    t_lost = time.monotonic()
    assert listener.wait_for(lambda: publishing(listener, t_lost), 20.0), "forces stopped with the IMU"
    # back, still in NDOF: the firmware's CONFIG -> NDOF set-up spans the 19 ms mode switch
    t3 = time.monotonic()
    board.event("imu on")
    wait_ok(listener, t3)
    # a power glitch puts it back in CONFIG mode behind the board's back: the mode check (once a second)
    # sees it, and the firmware configures it again
    t3b = time.monotonic()
    board.event("imu reset")
    wait_fault(listener, "imu_lost", t3b)
    wait_ok(listener, time.monotonic())

    # FSR 18 (Mega A1) shorted to the 3.3 V rail, then FSR 7 (ADS1015 U2 AIN2) too
    t4 = time.monotonic()
    board.event("v 18 3.3")
    st = wait_fault(listener, "adc_stuck:18", t4)
    assert "FSR 18" in st.message
    board.event("v 7 3.4")
    wait_fault(listener, "adc_stuck:7,18", t4)
    t5 = time.monotonic()
    board.event("v 18 0.5")
    board.event("v 7 0.5")
    wait_ok(listener, t5)
    assert listener.wait_for(lambda: publishing(listener, t5), 20.0)

    # an ADS1015 falls off the bus: its four channels are named
    t6 = time.monotonic()
    board.event("ads 2 off")
    wait_fault(listener, "adc_absent:5,6,7,8", t6)
    t7 = time.monotonic()
    assert listener.wait_for(lambda: publishing(listener, t7), 20.0)
    board_status = listener.statuses("fsr_imu_bridge: board", t6)[-1]
    values = {kv.key: kv.value for kv in board_status.values}
    assert values["corrupt_lines"] == "0" and values["connected"] == "True", values
