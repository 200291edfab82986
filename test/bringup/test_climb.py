"""The S2.2 climb sequence: torque pattern, FSR-triggered propagation, lift, settle, initial shape."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snake_bringup.climb import ARM_TIME, PUSH_TIME, ClimbError, ClimbOutput, ClimbSequence, Phase
from snake_core.config import SnakeConfig, load_config
from snake_core.signals import MODE_VELOCITY


@pytest.fixture(scope="module")
def config() -> SnakeConfig:
    return load_config()


def feed(seq: ClimbSequence, t0: float, t1: float, angles: np.ndarray, forces: np.ndarray) -> ClimbOutput:
    """Updates every 10 ms from t0 to t1 with the same inputs; the last output."""
    out = seq.update(t0, angles, forces)
    for t in np.arange(t0 + 0.01, t1 + 1e-9, 0.01):
        out = seq.update(float(t), angles, forces)
    return out


def test_pattern_propagates_when_the_wheel_at_the_bump_pushes(config: SnakeConfig) -> None:
    seq = ClimbSequence(config.robot, config.trial)
    angles = np.zeros(10)
    forces = np.zeros(10)
    forces[1] = 5.0  # wheel 2 bears weight on the ground behind the bump: not a push
    out = feed(seq, 0.0, 2.0, angles, forces)
    assert seq.bump_joint == 1
    assert out.phase is Phase.PUSHING and seq.bump_joint == 1
    assert out.torque.all()  # nothing ahead of joint 1 to let go
    assert out.command.goal[0] == pytest.approx(config.trial.climb_pitch)
    assert out.command.goal[9] == pytest.approx(config.robot.active_wheel.push_angle)
    assert out.command.name[-1] == "active_wheel" and out.command.mode[-1] == MODE_VELOCITY
    assert out.command.goal[-1] == pytest.approx(config.robot.active_wheel.spin_speed)
    forces[1] = 0.0  # joint 1 pitched up: wheel 2 hangs ...
    feed(seq, 2.01, 2.03 + ARM_TIME, angles, forces)
    assert seq.bump_joint == 1
    forces[1] = 1.0  # ... then bounces, shorter than PUSH_TIME: not a push
    feed(seq, 2.4, 2.4 + PUSH_TIME / 2, angles, forces)
    forces[1] = 0.0
    feed(seq, 2.5, 2.6, angles, forces)
    assert seq.bump_joint == 1
    forces[1] = 1.0  # ... then hits the bump
    out = feed(seq, 2.61, 2.63 + PUSH_TIME, angles, forces)
    assert seq.bump_joint == 2
    assert not out.torque[0] and out.torque[1:].all()  # joint 1 now conforms with torque off
    assert out.command.goal[1] == pytest.approx(config.trial.climb_pitch)
    # wheel 3, loaded on the ground from the start, does not propagate again until it has hung
    forces[2] = 3.0
    feed(seq, 2.8, 4.0, angles, forces)
    assert seq.bump_joint == 2


def test_operator_trigger_and_the_end_of_the_climb(config: SnakeConfig) -> None:
    seq = ClimbSequence(config.robot, config.trial)
    angles = np.zeros(10)
    forces = np.zeros(10)
    for i in range(6):
        seq.trigger(float(i))
    assert seq.bump_joint == 7 and seq.phase is Phase.PUSHING
    feed(seq, 6.0, 7.0, angles, forces)
    forces[7] = 1.0  # wheel 8, third from the tail, touches the bump
    out = feed(seq, 7.01, 10.0, angles, forces)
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


def test_a_climb_that_stops_propagating_ends_named(config: SnakeConfig) -> None:
    seq = ClimbSequence(config.robot, config.trial)
    stall = config.trial.climb_stall_time
    seq.update(0.0, np.zeros(10), np.zeros(10))
    seq.trigger(1.0)  # propagated to joint 2: the stall is counted from here
    assert seq.update(1.0 + stall - 0.1, np.zeros(10), np.zeros(10)).phase is Phase.PUSHING
    with pytest.raises(
        ClimbError, match=rf"stalled at joint 2: wheel 3 has not pushed the bump for {stall:.0f} s \(now 0.00 N"
    ):
        seq.update(1.0 + stall + 0.1, np.zeros(10), np.zeros(10))


def test_lift_gives_up_waiting_after_a_timeout(config: SnakeConfig) -> None:
    seq = ClimbSequence(config.robot, config.trial, bump_joint=7)
    seq.trigger(0.0)
    assert seq.phase is Phase.LIFTING
    out = seq.update(5.0, np.zeros(10), np.zeros(10))  # joint 10 never got there
    assert out.phase is Phase.SETTLING
    assert math.isclose(out.command.goal[9], config.robot.active_wheel.lift_angle)
