"""Every controller gives finite goals within the config limits for any valid observation; the builder's records."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from snake_controllers import registry
from snake_controllers.base import build_controller
from snake_controllers.observation import NEVER, ObservationBuilder
from snake_core.config import load_config
from snake_core.kinematics import link_pitches_from_imu
from snake_core.signals import MODE_CURRENT, MODE_POSITION, ContactReadings, ImuReading, MotorReadings

CONFIG = load_config()
LOWER = np.asarray(CONFIG.robot.joint_limits.lower)
UPPER = np.asarray(CONFIG.robot.joint_limits.upper)
NAMES = tuple(registry.names())


def angles() -> st.SearchStrategy[list[float]]:
    return st.lists(st.floats(-1.4, 1.4), min_size=10, max_size=10)


@settings(max_examples=40, deadline=None)
@given(
    name=st.sampled_from(NAMES),
    theta0=angles(),
    theta=angles(),
    current=st.lists(st.floats(-3.2, 3.2), min_size=10, max_size=10),
    force=st.lists(st.one_of(st.just(0.0), st.floats(0.0, 20.0)), min_size=10, max_size=10),
    phi_imu=st.floats(-math.pi, math.pi),
    dts=st.lists(st.sampled_from([0.0, 0.01, 0.01, 0.02, 0.5, 9.0]), min_size=1, max_size=6),
)
def test_any_valid_observation_gives_finite_goals_within_limits(
    name: str,
    theta0: list[float],
    theta: list[float],
    current: list[float],
    force: list[float],
    phi_imu: float,
    dts: list[float],
) -> None:
    ctrl = build_controller(name, CONFIG)
    builder = ObservationBuilder(CONFIG.robot, CONFIG.motors)
    ctrl.reset(0.0, theta0)
    t = 0.0
    names = CONFIG.robot.pitch_names
    for dt in dts:
        t += dt
        r = MotorReadings.empty(names, tuple(range(10)), stamp=t)
        r.valid[:] = True
        r.position[:] = theta
        r.current[:] = current
        builder.add_motors(r)
        f = np.asarray(force)
        builder.add_contact(ContactReadings(t, 0, t, f, f / 2, f / 2, f, f, f > 0))
        builder.add_imu(ImuReading(t, (1.0, 0.0, 0.0, 0.0), phi_imu))
        cmd = ctrl.update(t, builder.observation(t))
        assert np.all(np.isfinite(cmd.goal))
        assert len(cmd.name) == 19
        for k, n in enumerate(cmd.name):
            g = float(cmd.goal[k])
            if n.startswith("yaw_"):
                assert cmd.mode[k] == MODE_POSITION and g == 0.0
            elif cmd.mode[k] == MODE_CURRENT:
                assert abs(g) <= CONFIG.motors.current_limit
            else:
                j = int(n.split("_")[1]) - 1
                assert LOWER[j] <= g <= UPPER[j]
        assert cmd.goal_of("pitch_10") == pytest.approx(np.clip(theta0[9], LOWER[9], UPPER[9]))


def test_builder_maps_joints_by_name_and_keeps_stamps_per_sensor() -> None:
    b = ObservationBuilder(CONFIG.robot, CONFIG.motors)
    obs = b.observation(1.0)
    assert not b.has_motors and math.isinf(obs.age("motors")) and obs.motor_stamp == NEVER
    names = (*(f"pitch_{j}" for j in range(10, 0, -1)), "yaw_1")  # any order on the bus
    r = MotorReadings.empty(names, tuple(range(11)), stamp=0.90)
    r.valid[:] = True
    r.position[:10] = np.arange(10, 0, -1) * 0.1  # pitch_j reads 0.1 j
    r.current[:10] = np.arange(10, 0, -1) * 0.01
    b.add_motors(r)
    r2 = MotorReadings.empty(names, tuple(range(11)), stamp=0.93)
    r2.position[:] = 9.0  # an invalid servo keeps its previous reading
    r2.valid[0] = True  # only pitch_10 answered
    b.add_motors(r2)
    f = np.linspace(0.0, 0.9, 10)
    f[3] = math.nan
    b.add_contact(ContactReadings(0.95, 7, 0.95, f, f, f, f, f, f > 0))
    b.add_imu(ImuReading(0.97, (1.0, 0.0, 0.0, 0.0), 2.5))
    obs = b.observation(1.0)
    assert b.has_motors
    assert obs.theta[:9] == pytest.approx([0.1 * j for j in range(1, 10)])
    assert obs.theta[9] == 9.0
    assert obs.torque[:9] == pytest.approx([1.78 * 0.01 * j for j in range(1, 10)])
    assert obs.force[3] == 0.0  # a first reading of NaN counts as unloaded
    assert obs.force[2] == pytest.approx(0.2)
    g = np.full(10, 0.5)
    b.add_contact(ContactReadings(0.96, 8, 0.96, g, g, g, g, g, g > 0))
    g = np.full(10, math.nan)
    b.add_contact(ContactReadings(0.95, 9, 0.95, g, g, g, g, g, g > 0))
    assert b.observation(1.0).force.tolist() == [0.5] * 10  # a NaN later keeps the last good reading
    assert b.observation(1.0).contact_stamp == 0.96  # an out-of-order message does not roll time back
    # the 0.93 reading had invalid servos: stale data, so the motor age counts from the last complete one (0.9)
    assert (obs.age("motors"), obs.age("contact"), obs.age("imu")) == pytest.approx((0.10, 0.05, 0.03))
    assert obs.link_pitch == pytest.approx(link_pitches_from_imu(2.5, obs.theta, math.radians(15.0)))
