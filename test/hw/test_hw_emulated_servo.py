"""The emulated servo's position mode: a starved emulator's long step reaches the goal, never past it."""

from __future__ import annotations

import time

import pytest

from snake_hw.dynamixel import control_table as ct
from snake_hw.emulators.dynamixel_chain import TICKS_PER_RAD, EmulatedServo


def _held(goal: int, position: float) -> EmulatedServo:
    s = EmulatedServo(id=3, position=position)
    s.table[ct.OPERATING_MODE] = 3
    s.table[ct.TORQUE_ENABLE] = 1
    s.table[ct.BUS_WATCHDOG] = 0  # off: this test steps the model, it is not a host going silent
    s.put(ct.GOAL_POSITION, 4, goal)
    return s


@pytest.mark.parametrize("dt", [0.001, 0.02, 0.2, 0.5, 2.0])
def test_a_long_step_never_overshoots_the_goal(dt: float) -> None:
    """Seen in a loaded make test: steps of a few hundred ms rang 1,300 ticks about a held goal."""
    s = _held(3186, 4500.0)
    now = time.monotonic()
    for _ in range(200):
        before = s.position
        now += dt
        s.step(dt, now)
        assert 3186 <= s.position <= before  # approaches from above, never crosses
        assert abs(s.velocity) <= 6.0 * TICKS_PER_RAD + 1e-6
    if dt >= 0.02:
        assert abs(s.position - 3186) < 1.0


def test_the_approach_is_first_order_at_6_rad_s_at_most() -> None:
    """Small errors close with the 0.05 s time constant; a large one at the 6 rad/s ceiling."""
    s = _held(2100, 2048.0)
    s.step(0.05, time.monotonic())
    assert s.position - 2048.0 == pytest.approx(52.0 * (1.0 - 0.36788), rel=1e-3)
    far = _held(2048 + 3000, 2048.0)
    far.step(0.1, time.monotonic())
    assert far.position - 2048.0 == pytest.approx(0.6 * TICKS_PER_RAD, rel=1e-9)
