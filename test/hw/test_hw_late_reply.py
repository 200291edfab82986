"""A reply that comes after its request gave up is never taken for the next request (Protocol 2.0 has no request numbers)."""

from __future__ import annotations

from pathlib import Path

from snake_core.config import load_config
from snake_hw.dynamixel.client import DynamixelBus
from snake_hw.emulators.dynamixel_chain import DynamixelChain

CFG = load_config()


def test_a_late_start_up_reply_is_dropped_not_read_as_the_next_register(tmp_path: Path) -> None:
    """Seen under CI load: a late Firmware Version (addr 6) reply was read as the Baud Rate (addr 8)."""
    ids = [*CFG.motors.pitch_ids, *CFG.motors.yaw_ids]
    chain = DynamixelChain.for_config(tmp_path / "ttyDXL", ids, CFG.motors.active_wheel_id, firmware=48)
    victim = chain.servo(CFG.motors.yaw_ids[0])
    late = 1
    victim.late_replies = late  # its first reply (to the ping) comes 80 ms late, past the wait
    with chain:
        bus = DynamixelBus(CFG.motors, CFG.robot, port=str(chain.path))
        try:
            bus.open(enable_torque=False)  # raised "has baud code 48 (addr 8)" before the drain
            servo = next(s for s in bus.servos if s.id == victim.id)
            assert servo.firmware == 48 and servo.model == victim.model
            assert victim.late_replies == 0
            assert bus.stats.comm_errors >= late
        finally:
            bus.close()
