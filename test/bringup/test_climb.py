"""The S2.2 climb sequence: torque pattern, FSR-triggered propagation, lift, settle, initial shape."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snake_bringup.climb import ClimbError, ClimbSequence, Phase
from snake_core.config import SnakeConfig, load_config
from snake_core.signals import MODE_VELOCITY


@pytest.fixture(scope="module")
def config() -> SnakeConfig:
    return load_config()


def test_pattern_propagates_when_the_wheel_at_the_bump_pushes(config: SnakeConfig) -> None:
    seq = ClimbSequence(config.robot, config.trial)
    angles = np.zeros(10)
    forces = np.zeros(10)
    out = seq.update(0.0, angles, forces)
    assert out.phase is Phase.PUSHING and seq.bump_joint == 1
    assert out.torque.all()  # nothing ahead of joint 1 to let go
    assert out.command.goal[0] == pytest.approx(config.trial.climb_pitch)
    assert out.command.goal[9] == pytest.approx(config.robot.active_wheel.push_angle)
    assert out.command.name[-1] == "active_wheel" and out.command.mode[-1] == MODE_VELOCITY
    assert out.command.goal[-1] == pytest.approx(config.robot.active_wheel.spin_speed)
    forces[1] = 1.0  # wheel 2 (at joint 1) hits the bump
    out = seq.update(0.1, angles, forces)
    assert seq.bump_joint == 2
    assert not out.torque[0] and out.torque[1:].all()  # joint 1 now conforms with torque off
    assert out.command.goal[1] == pytest.approx(config.trial.climb_pitch)
    # the same wheel still pushing does not propagate again
    seq.update(0.2, angles, forces)
    assert seq.bump_joint == 2


def test_operator_trigger_and_the_end_of_the_climb(config: SnakeConfig) -> None:
    seq = ClimbSequence(config.robot, config.trial)
    angles = np.zeros(10)
    forces = np.zeros(10)
    for i in range(6):
        seq.trigger(float(i))
    assert seq.bump_joint == 7 and seq.phase is Phase.PUSHING
    forces[7] = 1.0  # wheel 8, third from the tail, touches the bump
    out = seq.update(10.0, angles, forces)
    assert out.phase is Phase.LIFTING
    assert out.command.goal[-1] == 0.0  # active wheel stopped
    assert out.command.goal[9] == pytest.approx(config.robot.active_wheel.lift_angle)
    angles[9] = config.robot.active_wheel.lift_angle
    angles[:9] = np.linspace(0.3, -0.3, 9)
    out = seq.update(10.5, angles, forces)
    assert out.phase is Phase.SETTLING and not out.torque[:9].any() and out.torque[9]
    out = seq.update(10.5 + config.trial.settle_time, angles, forces)
    assert out.phase is Phase.DONE and out.torque.all()
    assert seq.initial_shape is not None
    np.testing.assert_allclose(seq.initial_shape, angles)
    np.testing.assert_allclose(out.command.goal[:10], angles)


def test_climb_timeout(config: SnakeConfig) -> None:
    seq = ClimbSequence(config.robot, config.trial)
    seq.update(0.0, np.zeros(10), np.zeros(10))
    with pytest.raises(ClimbError, match="not finished"):
        seq.update(config.trial.climb_timeout + 1.0, np.zeros(10), np.zeros(10))


def test_lift_gives_up_waiting_after_a_timeout(config: SnakeConfig) -> None:
    seq = ClimbSequence(config.robot, config.trial, bump_joint=7)
    seq.trigger(0.0)
    assert seq.phase is Phase.LIFTING
    out = seq.update(5.0, np.zeros(10), np.zeros(10))  # joint 10 never got there
    assert out.phase is Phase.SETTLING
    assert math.isclose(out.command.goal[9], config.robot.active_wheel.lift_angle)
