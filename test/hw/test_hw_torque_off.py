"""Torque off reaches every servo a lost reply did not: the safe state a trial ends in is never cut short."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

import pytest

from snake_core.config import load_config
from snake_hw.dynamixel.client import BusError, DynamixelBus
from snake_hw.emulators.dynamixel_chain import DynamixelChain

CFG = load_config()
PITCH = list(CFG.motors.pitch_ids)
IDS = [*PITCH, *CFG.motors.yaw_ids]


@contextlib.contextmanager
def powered_bus(tmp_path: Path) -> Iterator[tuple[DynamixelChain, DynamixelBus]]:
    """The emulated chain, and a bus brought up on it with torque on."""
    with DynamixelChain.for_config(tmp_path / "ttyDXL", IDS, CFG.motors.active_wheel_id) as chain:
        bus = DynamixelBus(CFG.motors, CFG.robot, port=str(chain.path))
        try:
            bus.open(enable_torque=True)
            assert all(chain.servo(i).torque for i in PITCH)
            yield chain, bus
        finally:
            bus.close()


def test_a_silent_servo_does_not_keep_the_others_powered(tmp_path: Path) -> None:
    with powered_bus(tmp_path) as (chain, bus):
        chain.servo(PITCH[0]).no_reply = True  # the first servo written: it stopped all before
        with pytest.raises(BusError, match="pitch_1"):
            bus.set_torque([], False)
        assert not any(chain.servo(i).torque for i in IDS if i != PITCH[0])


def test_a_late_reply_to_torque_off_is_tried_again(tmp_path: Path) -> None:
    with powered_bus(tmp_path) as (chain, bus):
        victim = chain.servo(PITCH[3])
        victim.late_replies = 3  # the three attempts of the first pass all time out
        bus.set_torque([], False)
        assert not any(chain.servo(i).torque for i in IDS)
        assert victim.late_replies == 0
