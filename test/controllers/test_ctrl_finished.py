"""When each controller says its propagation has finished (S2.3's end rule): not while the body still bends."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snake_controllers.base import Controller, build_controller, shape_settled
from snake_controllers.observation import Observation
from snake_core.config import SnakeConfig, load_config

THETA0 = np.radians([20.0, 15.0, -15.0, -15.0, -15.0, -15.0, 8.0, 23.0, 0.0, 75.0])
IMU_LEVEL = math.pi - math.radians(15.0)  # link 10 level


@pytest.fixture(scope="module")
def config() -> SnakeConfig:
    return load_config()


def run(ctrl: Controller, until: float, theta: np.ndarray, force: list[float], dt: float = 0.05) -> float | None:
    """Update from t = 0 to ``until``; the first time ``finished`` is set, or None."""
    ctrl.reset(0.0, theta)
    t = 0.0
    while t < until:
        t = round(t + dt, 6)
        ctrl.update(t, Observation.make(t, theta, force=force, imu_pitch=IMU_LEVEL))
        if ctrl.finished:
            return t
    return None


def test_shape_settled_threshold() -> None:
    assert shape_settled(np.radians([3.0, 3.0, 4.5, 3.0]))
    assert not shape_settled(np.radians([0.0, 0.0, 3.0, 0.0]))


def test_p_finishes_after_nine_periods(config: SnakeConfig) -> None:
    done = run(build_controller("P", config), 100.0, THETA0, [0.0] * 10)
    assert done is not None and 72.0 <= done < 72.2


def test_p_hc_not_finished_while_the_head_still_bends(config: SnakeConfig) -> None:
    # F1 stays 0: Eq. 3 keeps lowering the head until the joint limit, and that bend is still travelling
    # down the body after nine periods, so the propagation has not finished there (it was, before)
    ctrl = build_controller("P+HC", config)
    assert run(ctrl, 75.0, THETA0, [0.0] * 10) is None
    assert not shape_settled(ctrl.update(75.05, Observation.make(75.05, THETA0, imu_pitch=IMU_LEVEL)).goal[:9])


def test_p_hc_finishes_once_the_shape_is_settled(config: SnakeConfig) -> None:
    # F1 = F-bar: Eq. 3 holds the head still, so after nine periods the whole body is at theta_1(0)-ish
    force = [0.25] + [1.0] * 9
    done = run(build_controller("P+HC", config), 90.0, THETA0, force)
    assert done is not None and 72.0 <= done < 72.2


def test_p_hc_tau_not_finished_by_the_clock_alone(config: SnakeConfig) -> None:
    # the measured shape has not moved at all: Eq. 4 has propagated nothing, whatever the time
    assert run(build_controller("P+HC-tau", config), 80.0, THETA0, [0.0] * 10, dt=0.5) is None
    uniform = np.radians([10.0] * 9 + [75.0])
    done = run(build_controller("P+HC-tau", config), 80.0, uniform, [0.0] * 10, dt=0.5)
    assert done is not None and 72.0 <= done <= 72.5


def test_p_bc_not_finished_while_conformation_still_bends(config: SnakeConfig) -> None:
    # every wheel out of contact: rules 2B/2C keep bending the body after one body length of travel
    ctrl = build_controller("P+BC(A)", config)
    assert run(ctrl, 55.0, THETA0, [0.0] * 10, dt=0.05) is None
    assert ctrl.status_values()["travel"] >= 1.0  # the old rule would have ended here


def test_p_bc_finishes_after_a_body_length_when_straight(config: SnakeConfig) -> None:
    straight = np.radians([0.0] * 9 + [75.0])
    done = run(build_controller("P+BC(A)", config), 55.0, straight, [1.0] * 10, dt=0.05)
    assert done is not None and 49.9 <= done <= 50.1
