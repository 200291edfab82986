"""The twin's physics against the paper: weight, the S1.3 drag test, stall shutdown, FSRs, settling, determinism."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from snake_core.config import SnakeConfig, load_config
from snake_core.fsr import G, voltage_from_force
from snake_core.signals import HW_ERROR_OVERLOAD, MODE_POSITION, JointCommand
from snake_hw.twin import ModelOptions, Twin, TwinError


@pytest.fixture(scope="module")
def config() -> SnakeConfig:
    return load_config()


def position(names: tuple[str, ...], goals: list[float], stamp: float = 0.0) -> JointCommand:
    return JointCommand(stamp, names, np.full(len(names), MODE_POSITION, dtype=np.uint8), np.array(goals, dtype=float))


def test_twin_weight_on_flat_ground(config: SnakeConfig) -> None:
    twin = Twin(config, "i", seed=0, placement="straight", options=ModelOptions(flat_ground=True))
    twin.set_torque((), True)
    twin.step(1.5)
    total = np.zeros(6)
    f6 = np.zeros(6)
    for i in range(twin.data.ncon):
        mujoco.mj_contactForce(twin.model, twin.data, i, f6)
        total[:3] += f6[:3] @ twin.data.contact.frame[i].reshape(3, 3)
    weight = config.robot.total_mass * 9.81
    assert total[2] == pytest.approx(weight, rel=0.02)
    # the FSR wheels carry all of it but what the tail wheel at joint 10 takes
    assert 0.7 * weight < twin.wheel_contact_forces()[:, 1].sum() < weight


def test_twin_s13_drag_friction(config: SnakeConfig) -> None:
    """S1.3: the straight robot dragged backward by a hanging mass; mu from the fitted acceleration."""
    m1, m2 = config.robot.total_mass, 0.6
    twin = Twin(
        config, "i", seed=0, placement="straight", head_x=0.5, options=ModelOptions(flat_ground=True, drag_mass=m2)
    )
    twin.set_torque((), True)
    x0, t0 = twin.wheel_track().x[0], twin.time
    ts, xs = [], []
    for _ in range(60):  # 60 frames at 60 Hz, as the ArUco tracking
        twin.step(1 / 60)
        ts.append(twin.time - t0)
        xs.append(x0 - twin.wheel_track().x[0])
    t, x = np.array(ts), np.array(xs)
    a = 2.0 * np.sum(x * t**2) / np.sum(t**4)  # least squares of x = a t^2 / 2
    mu = (m2 * G - (m1 + m2) * a) / (m1 * G)
    assert mu == pytest.approx(config.robot.wheels.friction, abs=0.01)
    assert x[-1] > 0.05  # it really slid


def test_twin_stall_trips_and_reboot_clears(config: SnakeConfig) -> None:
    """Joint 7 holding 7 cantilevered links (~6 N*m > 4.6 N*m stall) on a clamp like the S1.5 beam."""
    twin = Twin(
        config,
        "i",
        seed=0,
        placement="straight",
        head_x=0.5,
        head_z=0.8,
        options=ModelOptions(flat_ground=True, clamp_link=7),
    )
    twin.set_torque((), True)
    twin.step(0.5)
    assert twin.stalls == 0
    for _ in range(60):
        twin.step(0.1)
        if twin.stalls:
            break
    assert [t.joint for t in twin.trips] == ["pitch_7"]
    assert twin.trips[0].time >= config.sim.servo.overload_time
    twin.step(0.2)
    reading = twin.read().motors[-1]
    i = reading.index("pitch_7")
    assert reading.hardware_error[i] & HW_ERROR_OVERLOAD
    assert not reading.torque_enabled[i]
    assert reading.current[i] == 0.0  # torque dropped
    assert reading.torque_enabled[reading.index("pitch_3")]  # the light section is still held
    ok, message = twin.set_torque(("pitch_7",), True)
    assert not ok and "pitch_7" in message  # no torque until a reboot
    assert twin.reboot(()) == ["pitch_7"]
    twin.step(0.05)
    reading = twin.read().motors[-1]
    assert reading.hardware_error[i] == 0 and reading.torque_enabled[i]


def test_twin_light_section_does_not_trip(config: SnakeConfig) -> None:
    twin = Twin(
        config,
        "i",
        seed=0,
        placement="straight",
        head_x=0.5,
        head_z=0.8,
        options=ModelOptions(flat_ground=True, clamp_link=5),
    )
    twin.set_torque((), True)
    twin.step(config.sim.servo.overload_time + 1.0)
    assert twin.stalls == 0


@pytest.fixture(scope="module")
def settled_i(config: SnakeConfig) -> tuple[Twin, np.ndarray]:
    twin = Twin(config, "i", seed=2)
    shape = twin.start()
    return twin, shape


def test_twin_settles_onto_terrain_case_i(config: SnakeConfig, settled_i: tuple[Twin, np.ndarray]) -> None:
    twin, shape = settled_i
    assert np.all(np.abs(twin.clearance()) < 0.005)
    track = twin.wheel_track()
    assert track.x[7] == pytest.approx(config.sim.placement.wheel8_x, abs=0.01)  # wheel 8 on the bump (S2.2)
    assert track.z[7] > config.robot.wheels.radius + 0.01
    assert track.x[0] > config.terrain.main_bump.length  # head past the downhill, Fig. 6(a)
    assert shape[-1] == pytest.approx(config.robot.active_wheel.lift_angle, abs=math.radians(1))
    assert twin.torque_on.all()


def test_twin_fsr_matches_normal_force_and_zero_in_air(config: SnakeConfig) -> None:
    twin = Twin(config, "i", seed=4)
    shape = twin.start()
    twin.read()
    # lift the head: a positive theta_1 lifts the anterior part (docs/conventions.md)
    twin.write(position(("pitch_1",), [shape[0] + 0.6]))
    twin.step(1.0)
    contact = twin.read().contacts[-1]
    truth = twin.last_contact_truth
    assert twin.wheel_track().z[0] > config.robot.wheels.radius + 0.01
    assert contact.force[0] == 0.0 and contact.voltage_left[0] == 0.0 and not contact.contact[0]
    loaded = truth > 0.3
    assert loaded.sum() >= 6
    np.testing.assert_allclose(contact.force[loaded], truth[loaded], rtol=0.05)
    np.testing.assert_array_equal(contact.force[truth == 0.0], 0.0)


def test_twin_fsr_voltages_follow_the_calibration(config: SnakeConfig) -> None:
    twin = Twin(config, "i", seed=0)
    forces = np.linspace(0.0, 12.0, 10)
    volts = twin.fsr.voltages(forces)
    c = config.sensors.fsr
    for n, fit in enumerate(config.fsr_calibration.sensors):
        expected = voltage_from_force(forces[n // 2] / 2, fit.k, fit.b, c.v_ref, c.r_m)
        assert volts[n] == pytest.approx(expected, abs=0.005)
    assert volts[0] == 0.0 and volts[1] == 0.0


def test_twin_start_applies_case_load(config: SnakeConfig) -> None:
    twin = Twin(config, "iii", seed=1)
    twin.step(0.1)
    assert twin.backward_load == 0.0  # no load while settling
    twin.start()
    twin.step(0.01)
    assert twin.backward_load == pytest.approx(2.9)
    force = twin.data.xfrc_applied[twin.model.body("link_10").id]
    np.testing.assert_allclose(force[:3], [-2.9, 0.0, 0.0])


def test_twin_deterministic_for_a_seed(config: SnakeConfig) -> None:
    runs = []
    for seed in (7, 7, 8):
        twin = Twin(config, "v", seed=seed)
        shape = twin.start()
        twin.write(position(twin.pitch_names[:3], list(shape[:3] + 0.2)))
        twin.step(0.5)
        r = twin.read()
        runs.append((shape, r.contacts[-1].voltage_left, r.tracks[-1].x, r.imu[-1].pitch))
    for x, y in zip(runs[0], runs[1], strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(runs[0][1], runs[2][1])


def test_twin_fast_path_moves_as_the_general_path(config: SnakeConfig) -> None:
    """The controller's command (pitch and yaw goals, position mode) takes Twin's fast path: same motion, bit for bit."""
    names = (*config.robot.pitch_names, *(f"yaw_{j}" for j in range(1, config.robot.n_pitch)))
    modes = np.full(len(names), MODE_POSITION, dtype=np.uint8)
    runs = []
    for general in (False, True):
        twin = Twin(config, "i", seed=3)
        shape = twin.start()
        taken: list[bool] = []
        if general:  # a route that names the wheel never takes the fast path
            at = np.arange(config.robot.n_pitch)
            twin._routes[names] = (at, at.astype(int), True)

        def spy(command: JointCommand, codes: np.ndarray, fast=twin._position_goals, taken=taken) -> bool:  # type: ignore[no-untyped-def]
            taken.append(fast(command, codes))
            return taken[-1]

        twin._position_goals = spy  # type: ignore[method-assign]
        for k in range(60):
            goals = np.concatenate(
                [shape + 0.3 * math.sin(0.2 * k) + (k % 7 == 0) * 5.0, np.zeros(len(names) - shape.size)]
            )
            twin.write(JointCommand(twin.time, names, modes, goals))  # out of range every 7th: clipped alike
            twin.step(0.01)
        assert len(taken) > 50 and (not any(taken) if general else all(taken))  # its own path, every tick
        runs.append((twin.data.qpos.copy(), twin.data.qvel.copy(), twin.goal_position.copy()))
    for a, b in zip(runs[0], runs[1], strict=True):
        np.testing.assert_array_equal(a, b)


def test_twin_streams_and_records(config: SnakeConfig, settled_i: tuple[Twin, np.ndarray]) -> None:
    twin, _ = settled_i
    twin.read()
    t0 = twin.time
    twin.step(2.0)
    r = twin.read()
    assert len(r.motors) == pytest.approx(2.0 * config.motors.rate, abs=1)
    assert len(r.contacts) == len(r.imu) == len(r.link_pitches) == pytest.approx(2.0 * config.sensors.rate, abs=1)
    assert len(r.tracks) == pytest.approx(2.0 * config.sim.tracking_rate, abs=1)
    assert all(t0 < m.stamp <= twin.time for m in r.motors)
    m = r.motors[-1]
    assert m.name[:10] == config.robot.pitch_names and m.name[10:] == tuple(f"yaw_{j}" for j in range(1, 10))
    assert m.id == tuple(config.motors.pitch_ids) + tuple(config.motors.yaw_ids)
    tick = 2 * math.pi / 4096
    np.testing.assert_allclose(np.round(m.position / tick) * tick, m.position, atol=1e-12)
    step = config.sim.servo.current_step
    np.testing.assert_allclose(np.round(m.current / step) * step, m.current, atol=1e-12)
    np.testing.assert_allclose(m.effort, config.motors.torque_constant * m.current)
    # the S1.2 estimate from the IMU and encoders recovers the true link pitches
    np.testing.assert_allclose(r.link_pitches[-1].pitch, twin.link_pitches(), atol=math.radians(1.0))
    assert r.tracks[-1].name == (*config.robot.wheel_names, "active_wheel")


def test_twin_signs_follow_conventions(config: SnakeConfig) -> None:
    twin = Twin(config, "i", seed=0, placement="straight", head_x=0.5, options=ModelOptions(flat_ground=True))
    twin.set_torque((), True)
    twin.write(position(("pitch_1",), [0.5]))
    twin.step(1.0)
    phi = twin.link_pitches()
    assert phi[0] == pytest.approx(phi[1] + twin.joint_angles()[0], abs=1e-3)  # theta_1 = phi_0 - phi_1
    assert phi[0] > 0.3  # nose up
    assert twin.read().motors[-1].current[0] > 0.0  # holding the head up takes positive torque


def test_twin_model_follows_config(config: SnakeConfig, config_copy) -> None:
    import dataclasses

    links = dataclasses.replace(config.robot.links, length=(0.12,) * 10 + (0.093,))
    changed = dataclasses.replace(config, robot=dataclasses.replace(config.robot, links=links))
    twin = Twin(changed, "i", seed=0, placement="straight", options=ModelOptions(flat_ground=True))
    x = twin.wheel_track().x
    assert x[0] - x[1] == pytest.approx(0.12)


def test_twin_rejects_bad_input(config: SnakeConfig) -> None:
    twin = Twin(config, "i", seed=0)
    with pytest.raises(TwinError, match="pitch_11"):
        twin.write(position(("pitch_11",), [0.0]))
    with pytest.raises(ValueError, match="pitch_2"):
        twin.write(position(("pitch_1", "pitch_2"), [0.0, math.nan]))
    with pytest.raises(TwinError, match="case"):
        Twin(config, "vi")
    assert np.all(np.isfinite(twin.data.ctrl))


def test_twin_first_reading_of_limp_servos_has_no_current(config: SnakeConfig) -> None:
    # the placement's forward pass once ran with the model's position gains: the t = 0 reading showed
    # stall currents on servos whose torque is off
    twin = Twin(config, "i", seed=0)
    twin.set_torque(config.robot.pitch_names[:-1], False)
    twin.step(0.01)
    first = twin.read().motors[0]
    assert first.stamp == pytest.approx(config.sim.timing.bus_read)  # sampled at t = 0, stamped after the read
    limp = np.asarray(first.current[:9])
    assert np.all(limp == 0.0), limp
    assert abs(float(first.current[9])) < 0.5 * twin.stall_torque / twin.k_tau  # joint 10 holds, unsaturated
