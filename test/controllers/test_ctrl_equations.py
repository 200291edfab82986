"""Eq. 1-5 and the controllers P, P+HC, P+HC-τ, P+HC+AP against values worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snake_controllers.base import Controller, build_controller
from snake_controllers.equations import eq1, eq2, eq3, eq4, eq5_push_rate, eq5_sum, period_index
from snake_controllers.observation import NEVER, Observation
from snake_core.config import SnakeConfig, load_config, load_dataclass
from snake_core.signals import MODE_CURRENT, MODE_POSITION

DEG = math.pi / 180.0
THETA0_DEG = [40.0, -30.0, 20.0, 10.0, 0.0, -10.0, 25.0, 5.0, -5.0, 75.0]
THETA0 = np.radians(THETA0_DEG)


@pytest.fixture(scope="module")
def config() -> SnakeConfig:
    return load_config()


def started(config: SnakeConfig, name: str, t0: float = 5.0, theta: np.ndarray = THETA0) -> Controller:
    ctrl = build_controller(name, config)
    ctrl.reset(t0, theta)
    return ctrl


def obs_at(t: float, theta: np.ndarray = THETA0, force: list[float] | None = None, **kw: object) -> Observation:
    return Observation.make(t, theta, force=force, imu_pitch=math.pi - math.radians(15.0), **kw)  # type: ignore[arg-type]


def pitch_goals_deg(cmd: object) -> np.ndarray:
    return np.degrees(np.asarray(cmd.goal[:10]))  # type: ignore[attr-defined]


# --- Eq. 1-2 and controller P -------------------------------------------------------------------


def test_period_index_counts_whole_periods_including_exact_boundaries() -> None:
    assert [period_index(t, 8.0) for t in (0.0, 7.99, 8.0, 15.999, 16.0, 72.0)] == [0, 0, 1, 1, 2, 9]
    # 800 ticks of 0.01 s land on 8 s only up to rounding: still period 1
    assert period_index(sum([0.01] * 800), 8.0) == 1


def test_eq1_interpolates_between_own_and_anterior_angle() -> None:
    snap = np.array([1.0, 2.0, -4.0])
    # a quarter into period 3 (T = 8 s): 1/4 of the anterior angle, 3/4 of the own angle
    out = eq1(3 * 8.0 + 2.0, 3, 8.0, snap)
    assert out.tolist() == pytest.approx([1.0, 0.25 * 1.0 + 0.75 * 2.0, 0.25 * 2.0 + 0.75 * -4.0])


def test_eq2_decays_linearly_and_stays_zero() -> None:
    assert eq2(0.0, 8.0, 0.4) == pytest.approx(0.4)
    assert eq2(2.0, 8.0, 0.4) == pytest.approx(0.3)
    assert eq2(6.0, 8.0, 0.4) == pytest.approx(0.1)
    assert eq2(8.0, 8.0, 0.4) == 0.0
    assert eq2(30.0, 8.0, 0.4) == 0.0


@pytest.mark.parametrize(
    ("t_rel", "expected_deg"),
    [
        # t = 2 s of period 0: head 40 * 6/8; joint i: theta_{i-1}(0) / 4 + theta_i(0) * 3/4
        (2.0, [30.0, -12.5, 7.5, 12.5, 2.5, -7.5, 16.25, 10.0, -2.5]),
        # t = T: everything shifted one joint back, head straight
        (8.0, [0.0, 40.0, -30.0, 20.0, 10.0, 0.0, -10.0, 25.0, 5.0]),
        # half-way through period 1
        (12.0, [0.0, 20.0, 5.0, -5.0, 15.0, 5.0, -5.0, 7.5, 15.0]),
        (16.0, [0.0, 0.0, 40.0, -30.0, 20.0, 10.0, 0.0, -10.0, 25.0]),
        # after nine periods the shape has left the controlled joints
        (72.0, [0.0] * 9),
    ],
)
def test_p_follows_eq1_and_eq2(config: SnakeConfig, t_rel: float, expected_deg: list[float]) -> None:
    ctrl = started(config, "P")
    cmd = ctrl.update(5.0 + t_rel, obs_at(5.0 + t_rel))
    got = pitch_goals_deg(cmd)
    assert got[:9].tolist() == pytest.approx(expected_deg, abs=1e-9)
    assert got[9] == pytest.approx(75.0)  # the active-wheel lift held at its recorded angle
    assert all(cmd.mode_of(n) == MODE_POSITION for n in cmd.name)
    assert all(cmd.goal_of(f"yaw_{j}") == 0.0 for j in range(1, 10))
    assert ctrl.finished == (t_rel >= 72.0)


def test_p_at_100_hz_is_continuous_across_period_boundaries(config: SnakeConfig) -> None:
    ctrl = started(config, "P", t0=0.0)
    prev = None
    worst = 0.0
    for k in range(1, 1601):
        goals = ctrl.update(k * 0.01, obs_at(k * 0.01)).goal[:9]
        if prev is not None:
            worst = max(worst, float(np.max(np.abs(goals - prev))))
        prev = goals
    # the largest Eq. 1 speed is |40 - (-30)| deg / 8 s = 8.75 deg/s, i.e. 0.0875 deg per tick
    assert math.degrees(worst) == pytest.approx(0.0875, rel=1e-6)
    assert np.degrees(prev).tolist() == pytest.approx([0.0, 0.0, 40.0, -30.0, 20.0, 10.0, 0.0, -10.0, 25.0], abs=1e-6)


# --- Eq. 3 and controller P+HC ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("force", "rate"),
    [
        (0.25, 0.0),  # at F-bar: no motion
        (0.30, 0.4 * 0.05),  # inside the band: k1 (F1 - F-bar)
        (0.10, 0.4 * -0.15),
        (0.50, 0.4 * 0.25),  # at the band edge the saturated branch gives the same value
        (3.00, 0.4 * 0.25),  # beyond: k1 dFmax sgn
        (0.00, -0.4 * 0.25),  # no contact: the head bends down at 0.1 rad/s
    ],
)
def test_eq3_inside_and_beyond_saturation(force: float, rate: float) -> None:
    assert eq3(force, 0.4, 0.25, 0.25) == pytest.approx(rate)


def test_p_hc_integrates_eq3_and_propagates_the_head_at_the_boundary(config: SnakeConfig) -> None:
    ctrl = started(config, "P+HC", t0=0.0)
    for k in range(1, 101):  # 1 s with F1 = 0.35 N: 0.4 * 0.1 = 0.04 rad/s
        cmd = ctrl.update(k * 0.01, obs_at(k * 0.01, force=[0.35] + [1.0] * 9))
    assert cmd.goal_of("pitch_1") == pytest.approx(THETA0[0] + 0.04, abs=1e-9)
    # body still Eq. 1 from the initial shape: at 1 s, w = 1/8
    assert cmd.goal_of("pitch_2") == pytest.approx(THETA0[0] / 8 + THETA0[1] * 7 / 8)
    for k in range(101, 801):  # then 7 s with no head contact: -0.1 rad/s
        cmd = ctrl.update(k * 0.01, obs_at(k * 0.01, force=[0.0] * 10))
    head_at_t = THETA0[0] + 0.04 - 0.7
    assert cmd.goal_of("pitch_1") == pytest.approx(head_at_t, abs=1e-9)
    # at t = T, Eq. 1 has brought joint 2 to theta_1(0) ...
    assert cmd.goal_of("pitch_2") == pytest.approx(THETA0[0], abs=1e-9)
    assert cmd.goal_of("pitch_3") == pytest.approx(THETA0[1], abs=1e-9)
    for k in range(801, 1601):
        cmd = ctrl.update(k * 0.01, obs_at(k * 0.01, force=[0.0] * 10))
    # ... and at 2T to theta_1(T): the conformed head angle, not Eq. 2's zero
    assert cmd.goal_of("pitch_2") == pytest.approx(head_at_t, abs=1e-9)
    assert cmd.goal_of("pitch_3") == pytest.approx(THETA0[0], abs=1e-9)
    assert cmd.goal_of("pitch_1") == pytest.approx(head_at_t - 0.8, abs=1e-9)


# --- Eq. 4 and controller P+HC-τ ----------------------------------------------------------------


def test_eq4_currents() -> None:
    theta = np.array([0.2, 0.5, 0.5, -0.1, 0.0])
    assert eq4(theta, 4, -0.016, -0.53).tolist() == pytest.approx([-0.016, -0.53 * 0.3, 0.0, -0.53 * -0.6])


def test_p_hc_tau_commands_eq4_currents_with_joint_10_and_yaw_in_position(config: SnakeConfig) -> None:
    ctrl = started(config, "P+HC-tau")
    theta = np.radians([10.0, 20.0, 20.0, -40.0, 0.0, 0.0, 0.0, 0.0, 30.0, 75.0])
    cmd = ctrl.update(5.01, obs_at(5.01, theta))
    currents = cmd.goal[:9]
    d = np.radians([10.0, 0.0, -60.0, 40.0, 0.0, 0.0, 0.0, 30.0])  # theta_i - theta_{i-1}, i = 2..9
    # head toward the terrain: positive current lifts it (docs/conventions.md), so -I_head
    assert currents.tolist() == pytest.approx([-0.016, *(-0.53 * d)])
    assert all(cmd.mode_of(f"pitch_{j}") == MODE_CURRENT for j in range(1, 10))
    assert cmd.mode_of("pitch_10") == MODE_POSITION and cmd.goal_of("pitch_10") == pytest.approx(THETA0[9])
    assert all(cmd.mode_of(f"yaw_{j}") == MODE_POSITION for j in range(1, 10))


def test_p_hc_tau_currents_never_exceed_the_current_limit(config: SnakeConfig) -> None:
    from snake_controllers.controllers.p_hc_tau import PHcTau

    params = load_dataclass(PHcTau.Params, {"kp": "-5 A/rad"}, "controllers.yaml", "controllers.params.P+HC-tau")
    ctrl = PHcTau(params, config.robot, config.motors)
    ctrl.reset(0.0, THETA0)
    theta = np.radians([-90.0, 90.0, -90.0, -80.0, -80.0, -80.0, -80.0, -80.0, -80.0, 75.0])
    cmd = ctrl.update(0.01, obs_at(0.01, theta))
    limit = config.motors.current_limit
    assert cmd.goal_of("pitch_2") == -limit  # -5 * pi would be -15.7 A
    assert cmd.goal_of("pitch_3") == limit
    assert cmd.goal_of("pitch_4") == pytest.approx(-5.0 * math.radians(10.0))  # inside: untouched


# --- Eq. 5 and controllers P+HC+AP --------------------------------------------------------------


def _ap_observation(t: float) -> Observation:
    theta = THETA0.copy()
    current = np.array([0.1, 0.2, -0.3, 0.4, 0.0, 0.5, 0.0, -0.25, 0.2, 0.1])
    force = np.array([0.3, 1.0, 2.0, 0.5, 1.5, 0.0, 0.0, 0.0, 0.0, 4.0])
    pitch = np.radians([0.0, 10.0, 20.0, -30.0, 40.0, 0.0, 0.0, 0.0, 0.0, 15.0, 60.0])
    return Observation(
        t=t,
        theta=theta,
        current=current,
        torque=1.78 * current,
        force=force,
        imu_pitch=0.0,
        link_pitch=pitch,
        motor_stamp=t,
        contact_stamp=t,
        imu_stamp=t,
    )


def test_eq5_sum_for_joint_2_by_hand() -> None:
    obs = _ap_observation(0.0)
    weight = np.array([2.94] * 9 + [5.88])
    # i = 2, n_a = 0, n_p = 2: j = 2, 3, 4 with F_{j+1} = wheels 3, 4, 5 and cos(phi_j)
    tau2, tau3, tau4 = 1.78 * 0.2, 1.78 * -0.3, 1.78 * 0.4
    expected = (
        -tau2 * (-2.0 + 2.94 * math.cos(math.radians(20.0)))
        - tau3 * (-0.5 + 2.94 * math.cos(math.radians(-30.0)))
        - tau4 * (-1.5 + 2.94 * math.cos(math.radians(40.0)))
    )
    got = eq5_sum(2, obs.torque, obs.force, obs.link_pitch, weight, 0, 2)
    assert got == pytest.approx(expected)
    assert eq5_push_rate(got, 0.08, 0.039) == pytest.approx(0.039 * math.tanh(0.08 * expected))
    # the printed index: cos(phi_{j+1})
    literal = (
        -tau2 * (-2.0 + 2.94 * math.cos(math.radians(-30.0)))
        - tau3 * (-0.5 + 2.94 * math.cos(math.radians(40.0)))
        - tau4 * (-1.5 + 2.94 * math.cos(0.0))
    )
    assert eq5_sum(2, obs.torque, obs.force, obs.link_pitch, weight, 0, 2, "paper_j+1") == pytest.approx(literal)


def test_eq5_window_is_cut_at_the_tail() -> None:
    obs = _ap_observation(0.0)
    weight = np.array([2.94] * 9 + [5.88])
    # i = 9: j = 9, 10; F_10 is wheel 10, F_11 does not exist (0); G_10 = 5.88 N on link 10
    tau9, tau10 = 1.78 * 0.2, 1.78 * 0.1
    expected = -tau9 * (-4.0 + 2.94 * math.cos(math.radians(15.0))) - tau10 * (
        0.0 + 5.88 * math.cos(math.radians(60.0))
    )
    assert eq5_sum(9, obs.torque, obs.force, obs.link_pitch, weight, 0, 2) == pytest.approx(expected)
    # n_a = 1 adds j = i - 1
    with_front = eq5_sum(9, obs.torque, obs.force, obs.link_pitch, weight, 1, 2)
    tau8 = 1.78 * -0.25  # F_9 = 0, phi_8 = 0
    assert with_front == pytest.approx(expected - tau8 * (-0.0 + 2.94 * math.cos(0.0)))
    assert with_front != pytest.approx(expected)


@pytest.mark.parametrize(("name", "sigma"), [("P+HC+AP(A)", 0.013), ("P+HC+AP(B)", 0.039)])
def test_ap_adds_eq5_speed_to_p_hc(config: SnakeConfig, name: str, sigma: float) -> None:
    ap = started(config, name, t0=0.0)
    hc = started(config, "P+HC", t0=0.0)
    obs = _ap_observation(0.01)
    diff = ap.update(0.01, obs).goal[:9] - hc.update(0.01, obs).goal[:9]
    weight = np.asarray(config.robot.links.mass[1:]) * 9.81  # G_j from the link masses (docs/twin.md)
    expected = [0.0] + [
        0.01 * sigma * math.tanh(0.08 * eq5_sum(i, obs.torque, obs.force, obs.link_pitch, weight, 0, 2))
        for i in range(2, 10)
    ]
    assert diff.tolist() == pytest.approx(expected, abs=1e-12)
    assert np.count_nonzero(diff) >= 5  # the test has teeth: pushing is not zero here


def test_ap_with_sigma_zero_is_p_hc(config: SnakeConfig) -> None:
    from snake_controllers.controllers.p_hc_ap_a import PHcApA

    params = load_dataclass(PHcApA.Params, {"sigma": 0.0}, "x.yaml", "controllers.params.P+HC+AP(A)")
    ap = PHcApA(params, config.robot, config.motors)
    ap.reset(0.0, THETA0)
    hc = started(config, "P+HC", t0=0.0)
    for k in range(1, 1000, 7):
        obs = _ap_observation(k * 0.01)
        assert ap.update(k * 0.01, obs).goal.tolist() == pytest.approx(hc.update(k * 0.01, obs).goal.tolist())


def test_controllers_refuse_to_run_before_reset_and_reject_bad_initial_shape(config: SnakeConfig) -> None:
    from snake_controllers.base import ControllerError

    ctrl = build_controller("P", config)
    with pytest.raises(ControllerError, match="reset"):
        ctrl.update(0.0, obs_at(0.0))
    with pytest.raises(ControllerError, match="10 finite"):
        ctrl.reset(0.0, [0.0] * 9)
    with pytest.raises(ControllerError, match="finite"):
        ctrl.reset(0.0, [math.nan] + [0.0] * 9)


def test_goals_are_clamped_to_joint_limits(config: SnakeConfig) -> None:
    theta = np.radians([99.0, -99.0, 99.0, -99.0, 99.0, -99.0, 99.0, -99.0, 99.0, 75.0])
    ctrl = started(config, "P+HC", t0=0.0, theta=theta)
    cmd = ctrl.update(30.0, obs_at(30.0, theta, force=[20.0] * 10))  # Eq. 3 wants 99 deg + 3 rad
    upper = np.asarray(config.robot.joint_limits.upper)
    lower = np.asarray(config.robot.joint_limits.lower)
    assert cmd.goal_of("pitch_1") == pytest.approx(upper[0])
    assert np.all(cmd.goal[:10] <= upper + 1e-12) and np.all(cmd.goal[:10] >= lower - 1e-12)


def test_observation_stamps_give_ages() -> None:
    obs = Observation.make(10.0, THETA0, stamps=9.8)
    assert obs.age("motors") == pytest.approx(0.2)
    assert Observation.make(1.0, THETA0).imu_stamp == NEVER
    assert math.isinf(Observation.make(1.0, THETA0).age("imu"))
