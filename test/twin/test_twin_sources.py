"""Each model of the twin against its own source: data sheet, e-manual, the methods' numbers, physical laws.

docs/twin.md's table names, for every physics number, the test here (or in test_twin_physics.py)
that checks it. None of these tests looks at a trial's outcome.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from snake_controllers.base import build_controller
from snake_controllers.controllers.active_pushing import PAPER_WEIGHTS
from snake_core.config import SnakeConfig, load_config
from snake_core.fsr import G
from snake_core.signals import HW_ERROR_OVERLOAD, MODE_CURRENT, MODE_POSITION, JointCommand
from snake_hw.twin import ModelOptions, Twin
from snake_hw.twin.model import ACTIVE_WHEEL_MASS

# bench/results.json (make bench on this machine): sensor message to the command computed with it,
# through the real controller node over Fast DDS
BENCH_SENSOR_TO_COMMAND_MEDIAN = 0.007  # s
BENCH_SENSOR_TO_COMMAND_P99 = 0.012  # s


@pytest.fixture(scope="module")
def config() -> SnakeConfig:
    return load_config()


def command(names: tuple[str, ...], mode: int, goals: list[float], stamp: float = 0.0) -> JointCommand:
    return JointCommand(stamp, names, np.full(len(names), mode, dtype=np.uint8), np.array(goals, dtype=float))


JOINT = "pitch_10"  # the rig's servo: turns the light module link against the clamped body
J = 9  # its index


def rig(config: SnakeConfig) -> Twin:
    """A bench rig: link 9 clamped, no gravity, joint 10 turning the module link (S1.5's beam, gravity off)."""
    twin = Twin(
        config,
        "i",
        seed=0,
        placement="straight",
        head_z=0.8,
        options=ModelOptions(flat_ground=True, gravity=False, clamp_link=9),
    )
    twin.set_torque((), True)
    return twin


def start_low(twin: Twin) -> int:
    """Joint 10 near its lower limit, at rest; returns its dof."""
    twin.data.qpos[twin._qadr[J]] = twin.lower[J] + math.radians(2.0)
    twin.data.qvel[:] = 0.0
    twin.goal_position[J] = twin.data.qpos[twin._qadr[J]]
    twin._apply_ctrl()
    mujoco.mj_forward(twin.model, twin.data)
    return int(twin._dadr[J])


def steady_speed(config: SnakeConfig, mode: int, load: float) -> float:
    """Joint 1's speed at full drive against a load torque (N*m) opposing it."""
    twin = rig(config)
    dof = start_low(twin)
    twin.data.qfrc_applied[dof] = -load
    goal = float(twin.upper[J]) if mode == MODE_POSITION else config.motors.current_limit
    twin.write(command((JOINT,), mode, [goal]))
    speeds = []
    for _ in range(40):
        twin.step(0.005)
        speeds.append(float(twin.data.qvel[dof]))
    return float(np.median(speeds[-8:]))


@pytest.mark.parametrize("mode", [MODE_POSITION, MODE_CURRENT])
def test_torque_speed_line_of_the_data_sheet_in_both_modes(config: SnakeConfig, mode: int) -> None:
    """XM430-W350 at 14 V (S1.1): the line through 4.6 N*m at stall and 53.9 rpm at no load, gear losses included."""
    servo = config.sim.servo
    # the 14 V point is the data sheet's 12 V and 14.8 V figures interpolated
    assert servo.stall_torque == pytest.approx(4.1 + (4.8 - 4.1) * 2.0 / 2.8, abs=0.01)
    assert servo.no_load_speed == pytest.approx((46 + (57 - 46) * 2.0 / 2.8) * 2 * math.pi / 60, rel=0.005)
    w0, ts = servo.no_load_speed, servo.stall_torque
    for fraction in (0.0, 0.5, 0.9):
        expected = w0 * (1.0 - fraction)
        assert steady_speed(config, mode, fraction * ts) == pytest.approx(expected, abs=0.02 * w0), fraction


def test_current_mode_below_the_line_gives_its_torque(config: SnakeConfig) -> None:
    """Inside the line the current loop holds k_tau * I whatever the speed (no back-EMF braking)."""
    twin = rig(config)
    dof = start_low(twin)
    servo = config.sim.servo
    k_tau = config.motors.torque_constant
    current = 1.0  # A: 1.78 N*m, under the line up to 0.61 of the no-load speed
    # the load leaves the gear's viscous loss at 1 rad/s unbalanced: the joint settles at 1 rad/s,
    # where back-EMF braking (absent under current control) would have held it to 1/17 of that
    load = k_tau * current - servo.friction - servo.damping * 1.0
    twin.data.qfrc_applied[dof] = -load
    twin.write(command((JOINT,), MODE_CURRENT, [current]))
    twin.step(1.0)
    assert float(twin.data.qvel[dof]) == pytest.approx(1.0, rel=0.05)
    reading = twin.read().motors[-1]
    assert reading.current[J] == pytest.approx(current, abs=0.01)


def test_static_friction_holds_below_mu_n_and_slides_above(config: SnakeConfig) -> None:
    """Coulomb's law with the S1.3 coefficient: no creep under 71 % of mu*N, a = (F - mu*N) / m above it."""
    mu = config.robot.wheels.friction
    mass = config.robot.total_mass
    mu_n = mu * mass * G
    results = {}
    for fraction in (0.71, 1.4):
        twin = Twin(config, "i", seed=0, placement="straight", head_x=0.5, options=ModelOptions(flat_ground=True))
        twin.set_torque((), True)
        twin.step(0.5)
        twin.set_backward_load(fraction * mu_n)
        twin.step(1.0)  # the elastic take-up of the joints and contacts
        x0, t0 = twin.wheel_track().x[0], twin.time
        xs, ts = [], []
        for _ in range(40):
            twin.step(0.05)
            xs.append(x0 - twin.wheel_track().x[0])
            ts.append(twin.time - t0)
        results[fraction] = (np.array(ts), np.array(xs))
    t, x = results[0.71]
    # S3.2 counts a wheel slower than 2 mm/s as not sliding; the twin's residual creep (soft contacts) is
    # 40 times below that (docs/twin.md, "Friction")
    assert x[-1] / t[-1] < 5e-5, x[-1] / t[-1]
    t, x = results[1.4]
    # sliding since the load came on: x = v0 t + a t^2 / 2 by least squares
    (_, v0, half_a) = np.polyfit(t, x, 2)[::-1]
    assert v0 > 0.0
    accel = 2.0 * half_a
    assert accel == pytest.approx((1.4 - 1.0) * mu_n / mass, rel=0.15)


def test_link_weights_are_the_g_j_of_eq5_in_twin_and_controller(config: SnakeConfig) -> None:
    twin = Twin(config, "i", seed=0)
    controller = build_controller("P+HC+AP(A)", config)
    body = [twin.model.body(f"link_{j}").mass[0] for j in range(1, 11)]
    body[-1] += ACTIVE_WHEEL_MASS  # the module's wheel is its own body in the model
    np.testing.assert_allclose(np.array(body) * G, controller.weight, rtol=1e-9)  # type: ignore[attr-defined]
    np.testing.assert_allclose(controller.weight, PAPER_WEIGHTS, rtol=1e-3)  # type: ignore[attr-defined]
    assert sum(config.robot.links.mass[:10]) == pytest.approx(3.0, rel=1e-3)  # the robot of Section 2.1
    r = config.robot.wheels.radius
    assert r + sum(config.robot.links.length) + config.robot.active_wheel.diameter / 2 == pytest.approx(1.18, abs=0.005)
    assert config.robot.wheels.diameter == pytest.approx(0.087)


def hold(config: SnakeConfig, fraction: float, duration: float = 10.0) -> tuple[Twin, float | None]:
    """Joint 1 holding its goal against a load of ``fraction`` of the stall torque: (twin, trip time after load)."""
    twin = rig(config)
    dof = start_low(twin)
    twin.write(command((JOINT,), MODE_POSITION, [0.0]))
    twin.step(0.5)
    # the load pulls joint 10 down; at 120 % it drags it to its lower limit, where the drive stays at its limit
    twin.data.qfrc_applied[dof] = -fraction * config.sim.servo.stall_torque
    t0 = twin.time
    while twin.time - t0 < duration - 1e-9:
        twin.step(0.01)
        if twin.trips:
            return twin, twin.trips[0].time - t0
    return twin, None


def test_overload_hold_test_90_100_120_percent(config: SnakeConfig) -> None:
    """The e-manual's Overload Error: a load beyond the maximum output (the drive at its PWM limit) trips."""
    t_trip = config.sim.servo.overload_time
    for fraction in (0.9, 1.0):
        twin, tripped = hold(config, fraction)
        assert tripped is None, fraction  # held for 10 s: at 100 % the load equals, not exceeds, the output
        assert twin.hw_error[J] == 0 and twin.torque_on[J]
    twin, tripped = hold(config, 1.2)
    # the drive reaches its limit within a bus cycle of the load, then counts overload_time
    assert tripped is not None and t_trip <= tripped <= t_trip + 0.1, tripped
    twin.step(0.1)
    reading = twin.read().motors[-1]
    assert reading.hardware_error[J] & HW_ERROR_OVERLOAD and not reading.torque_enabled[J]
    ok, _ = twin.set_torque((JOINT,), True)
    assert not ok  # Shutdown (addr 63): torque stays off until a reboot
    assert twin.reboot((JOINT,)) == [JOINT] and twin.torque_on[J]


def test_case_iv_plate_shape_lacks_the_push_point(config: SnakeConfig) -> None:
    """S2.3: recorded on the plate, the shape loses the downhill push points once the plate is gone.

    The plate leans tangent on the cap, so it covers every part of the downhill steeper than itself:
    after removal the wheels laid on it hang free (FSR 0) and no loaded wheel is on a slope steeper
    than the plate's. Laid over the bare terrain (case i) the same wheels push the steep downhill.
    """

    def settled(case: str) -> tuple[np.ndarray, np.ndarray, Twin]:
        twin = Twin(config, case, seed=1)
        twin.start()
        twin.read()
        twin.step(1.0)
        track = twin.wheel_track()
        slope = twin.terrain.closest(track.x[:10], track.z[:10]).slope
        return slope, np.asarray(twin.read().contacts[-1].force), twin

    plate_angle = Twin(config, "iv", seed=1).terrain_with_plate.plate.angle  # type: ignore[union-attr]
    slope_i, force_i, _ = settled("i")
    steep_i = slope_i < -plate_angle
    assert steep_i.sum() >= 2 and np.all(force_i[steep_i] > 0.0)  # case i pushes the steep downhill
    slope_iv, force_iv, twin = settled("iv")
    assert not twin.plate_present
    np.testing.assert_array_equal(force_iv[steep_i], 0.0)  # those wheels now hang above it
    assert np.all(slope_iv[force_iv > 0.0] >= -plate_angle - math.radians(1.0))


def test_fsr_threshold_rate_and_bridge_latency(config: SnakeConfig) -> None:
    twin = Twin(config, "i", seed=0)
    threshold = config.sim.fsr.threshold
    volts = twin.fsr.voltages(np.array([1.9 * threshold, 2.1 * threshold] + [0.0] * 8))
    assert volts[0] == volts[1] == 0.0  # 0.95 of the actuation force on each FSR of the pair: open circuit
    assert volts[2] > 0.0 and volts[3] > 0.0
    twin.start()
    twin.read()
    t0 = twin.time
    twin.step(2.0)
    r = twin.read()
    assert len(r.contacts) == pytest.approx(2.0 * config.sensors.rate, abs=2)
    lags = [c.stamp - c.board_time for c in r.contacts]
    np.testing.assert_allclose(lags, config.sim.timing.bridge_latency, atol=1e-9)
    assert all(c.stamp <= twin.time for c in r.contacts) and r.contacts[0].board_time >= t0 - 0.1


def test_unloaded_wheel_hangs_on_its_arm(config: SnakeConfig) -> None:
    """S1.4: lifted off the terrain, a wheel drops 3 mm on its arm below its joint."""
    twin = Twin(config, "i", seed=4)
    shape = twin.start()
    twin.write(command(("pitch_1",), MODE_POSITION, [shape[0] + 0.6]))
    twin.step(1.0)
    head = twin.data.xpos[twin._wheel_bodies[0]]
    normal = twin.data.xmat[twin._wheel_bodies[0]][[2, 8]]
    track = twin.wheel_track()
    travel = config.robot.wheels.arm_travel
    assert track.x[0] == pytest.approx(head[0] - travel * normal[0], abs=1e-9)
    assert track.z[0] == pytest.approx(head[2] - travel * normal[1], abs=1e-9)


def test_sensor_to_command_latency_matches_the_ros_graph(config: SnakeConfig) -> None:
    """In process, a motor reading reaches the 100 Hz controller as the bench measured through Fast DDS."""
    twin = Twin(config, "i", seed=0)
    shape = twin.start()
    twin.read()
    period = 1.0 / config.controllers.rate
    timing = config.sim.timing
    latencies = []
    for _ in range(1000):
        twin.step(period)
        for m in twin.read().motors:
            published = m.stamp + timing.bus_write
            # computed this tick, it reaches the bus node one more hop later
            latencies.append(twin.time - published + timing.ros_hop + timing.ros_hop_jitter)
        twin.write(command(config.robot.pitch_names[:9], MODE_POSITION, list(shape[:9]), twin.time))
    lat = np.array(latencies)
    assert np.median(lat) == pytest.approx(BENCH_SENSOR_TO_COMMAND_MEDIAN, abs=0.002)
    assert np.percentile(lat, 99) == pytest.approx(BENCH_SENSOR_TO_COMMAND_P99, abs=0.003)


def test_a_command_acts_on_the_next_bus_write(config: SnakeConfig) -> None:
    """The bus node writes once per 31 Hz cycle, after its read: a goal acts then, not at the next physics step."""
    timing = config.sim.timing
    rate = config.motors.rate
    acts = []
    for k in range(12):
        twin = Twin(config, "i", seed=k)
        shape = twin.start()
        twin.step(0.01 * (k + 1))
        t_write = twin.time
        goal = shape[0] + 0.1
        twin.write(command(("pitch_1",), MODE_POSITION, [goal]))
        while abs(twin.goal_position[0] - goal) > 1e-12:
            twin.step(twin.dt)
        t_act = twin.time
        acts.append(t_act - t_write)
        cycle = (t_act - timing.bus_read - timing.bus_write) * rate
        assert abs(cycle - round(cycle)) * (1.0 / rate) < twin.dt + 1e-9  # on the write schedule
        assert t_act - t_write >= timing.ros_hop + timing.bus_read + timing.bus_write - 1e-9
    assert max(acts) <= 1.0 / rate + timing.ros_hop + 5 * timing.ros_hop_jitter + 0.005 + 2 * twin.dt
