"""Torque off reaches every servo a lost reply did not: the safe state a trial ends in is never cut short."""

from __future__ import annotations

from pathlib import Path

import pytest

from snake_core.config import load_config
from snake_hw.dynamixel.client import BusError, DynamixelBus
from snake_hw.emulators.dynamixel_chain import DynamixelChain

CFG = load_config()
PITCH = list(CFG.motors.pitch_ids)


def _bus_with_torque(tmp_path: Path) -> tuple[DynamixelChain, list[int]]:
    ids = [*PITCH, *CFG.motors.yaw_ids]
    return DynamixelChain.for_config(tmp_path / "ttyDXL", ids, CFG.motors.active_wheel_id), ids


def test_a_silent_servo_does_not_keep_the_others_powered(tmp_path: Path) -> None:
    chain, ids = _bus_with_torque(tmp_path)
    with chain:
        bus = DynamixelBus(CFG.motors, CFG.robot, port=str(chain.path))
        try:
            bus.open(enable_torque=True)
            assert all(chain.servo(i).torque for i in PITCH)
            chain.servo(PITCH[0]).no_reply = True  # the first servo written: it stopped all before
            with pytest.raises(BusError, match="pitch_1"):
                bus.set_torque([], False)
            assert not any(chain.servo(i).torque for i in ids if i != PITCH[0])
        finally:
            bus.close()


def test_a_late_reply_to_torque_off_is_tried_again(tmp_path: Path) -> None:
    chain, ids = _bus_with_torque(tmp_path)
    with chain:
        bus = DynamixelBus(CFG.motors, CFG.robot, port=str(chain.path))
        try:
            bus.open(enable_torque=True)
            victim = chain.servo(PITCH[3])
            victim.late_replies = 3  # the three attempts of the first pass all time out
            bus.set_torque([], False)
            assert not any(chain.servo(i).torque for i in ids)
            assert victim.late_replies == 0
        finally:
            bus.close()
