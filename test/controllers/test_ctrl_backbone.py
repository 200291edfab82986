"""The backbone method of P+BC (Fig. 5(b)): each rule moves the right SCP the right way by the right amount."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from snake_controllers import backbone
from snake_controllers.base import build_controller
from snake_controllers.observation import Observation
from snake_core.config import SnakeConfig, load_config

L = np.full(10, 0.1)  # links 0..9 of the shipped robot
DELTA = 1e-4
DOWN = np.array([0.0, -1.0])


@pytest.fixture(scope="module")
def config() -> SnakeConfig:
    return load_config()


def straight() -> np.ndarray:
    return backbone.initial_scps(np.zeros(9), L)


def contact_except(*wheels: int) -> np.ndarray:
    c = np.ones(10, dtype=bool)
    for k in wheels:
        c[k - 1] = False
    return c


def test_initial_scps_sit_on_the_link_ends() -> None:
    pts = straight()
    assert pts.shape == (11, 2)
    assert pts[:, 0].tolist() == pytest.approx([-0.1 * k for k in range(11)])
    bent = backbone.initial_scps(np.radians([30.0] + [0.0] * 8), L)
    # theta_1 = 30 deg lifts the head: SCP 0 is 0.1 sin 30 above SCP 1
    assert bent[0] - bent[1] == pytest.approx([0.1 * math.cos(math.radians(30)), 0.05])
    assert backbone.joint_angles(bent) == pytest.approx(np.radians([30.0] + [0.0] * 8))


def test_rule_c_moves_a_lost_wheel_between_contacts_straight_down() -> None:
    moves = backbone.plan_moves(straight(), contact_except(5), np.zeros(9), DOWN, DELTA)
    # wheel 5 is SCP 4, between wheels 4 and 6 that touch: n_c = 1
    assert moves.rule.tolist() == [0, 0, 0, 0, backbone.RULE_C, 0, 0, 0, 0, 0, 0]
    assert moves.delta[4] == pytest.approx([0.0, -DELTA])
    assert np.count_nonzero(moves.delta) == 1


def test_rule_c_scales_with_links_to_the_nearest_contact() -> None:
    moves = backbone.plan_moves(straight(), contact_except(4, 5, 6), np.zeros(9), DOWN, DELTA)
    # SCPs 3, 4, 5 lost contact; 4 is two links from SCPs 2 and 6
    assert moves.rule[3:6].tolist() == [backbone.RULE_C] * 3
    assert moves.delta[3:6, 1] == pytest.approx([-DELTA, -2 * DELTA, -DELTA])
    assert moves.delta[3:6, 0] == pytest.approx([0.0, 0.0, 0.0])


def test_rule_c_follows_gravity_from_the_imu() -> None:
    # the SCP frame has the body level, but the IMU says it is pitched 30 deg nose up in the world
    down = backbone.gravity_down(0.0, math.radians(30.0))
    moves = backbone.plan_moves(straight(), contact_except(5), np.zeros(9), down, DELTA)
    assert moves.delta[4] == pytest.approx([-DELTA * 0.5, -DELTA * math.cos(math.radians(30.0))])


def test_rule_b_moves_a_lifted_head_normal_to_the_chord_to_the_contact() -> None:
    scps = backbone.initial_scps(np.radians([30.0] + [0.0] * 8), L)
    moves = backbone.plan_moves(scps, contact_except(1, 2), np.zeros(9), DOWN, DELTA)
    # wheels 1, 2 (SCPs 0, 1) hang ahead of wheel 3 (SCP 2), which touches: one end in contact
    assert moves.rule[:3].tolist() == [backbone.RULE_B, backbone.RULE_B, 0]
    # SCP 1 to SCP 2 is level: straight down by 1 link * delta
    assert moves.delta[1] == pytest.approx([0.0, -DELTA])
    # SCP 0 to SCP 2 drops 0.05 m over 0.1 + 0.1 cos 30: normal to that chord, downward, 2 links
    slope = math.atan2(0.05, 0.1 + 0.1 * math.cos(math.radians(30.0)))
    assert moves.delta[0] == pytest.approx([2 * DELTA * math.sin(slope), -2 * DELTA * math.cos(slope)])


def test_rule_b_also_applies_to_a_hanging_tail_section() -> None:
    moves = backbone.plan_moves(straight(), contact_except(9, 10), np.zeros(9), DOWN, DELTA)
    assert moves.rule[8:10].tolist() == [backbone.RULE_B, backbone.RULE_B]
    assert moves.delta[8:10, 1] == pytest.approx([-DELTA, -2 * DELTA])
    assert moves.rule[10] == 0  # joint 10 has no FSR: never moved by step 2


@pytest.mark.parametrize("bend_deg", [70.0, -70.0])
def test_rule_a_moves_an_overbent_joint_to_its_concave_side_by_three_delta(bend_deg: float) -> None:
    theta = np.zeros(9)
    theta[4] = math.radians(bend_deg)  # joint 5, at SCP 5 (wheel 6)
    scps = backbone.initial_scps(theta, L)
    moves = backbone.plan_moves(scps, contact_except(6), theta, DOWN, DELTA)
    assert moves.rule[5] == backbone.RULE_A
    move = moves.delta[5]
    assert float(np.hypot(*move)) == pytest.approx(3 * DELTA)
    # five straight links on either side: the local tangent is parallel to the neighbours' chord
    chord = scps[6] - scps[4]
    assert float(move @ chord) == pytest.approx(0.0, abs=1e-12)
    inside = (scps[4] + scps[6]) / 2 - scps[5]
    assert float(move @ inside) > 0.0  # toward the concave side
    # positive theta bends concave up (docs/conventions.md)
    assert math.copysign(1.0, float(move[1])) == math.copysign(1.0, bend_deg)


def test_rule_a_has_priority_and_below_60_deg_the_other_rules_apply() -> None:
    theta = np.zeros(9)
    theta[4] = math.radians(59.0)
    scps = backbone.initial_scps(theta, L)
    moves = backbone.plan_moves(scps, contact_except(6), theta, DOWN, DELTA)
    assert moves.rule[5] == backbone.RULE_C
    assert moves.delta[5] == pytest.approx([0.0, -DELTA])


def test_step_4_advances_the_head_by_delta_s_and_keeps_the_links() -> None:
    scps = straight()
    out, moves = backbone.step(scps, np.ones(10, dtype=bool), np.zeros(9), DOWN, L, delta=DELTA, advance=2e-4)
    assert not moves.rule.any()
    # all in contact on a straight line: the whole body slides 0.2 mm forward, still straight
    assert out - scps == pytest.approx(np.tile([2e-4, 0.0], (11, 1)), abs=1e-12)
    assert backbone.joint_angles(out) == pytest.approx(np.zeros(9), abs=1e-12)


def test_p_bc_controller_sags_the_body_at_a_lost_wheel(config: SnakeConfig) -> None:
    results = {}
    for name in ("P+BC(A)", "P+BC(B)", "P+BC(C)"):
        ctrl = build_controller(name, config)
        theta0 = np.array([0.0] * 9 + [math.radians(75.0)])
        ctrl.reset(0.0, theta0)
        force = np.full(10, 1.0)
        force[4] = 0.0  # wheel 5, at joint 4
        # IMU: link 10 is lifted 75 deg by joint 10, so link 9 (and the body) is level
        phi_imu = math.pi - math.radians(15.0) - math.radians(75.0)
        obs = Observation.make(0.01, theta0, force=force, imu_pitch=phi_imu)
        assert obs.link_pitch[9] == pytest.approx(0.0)
        goals = ctrl.update(0.01, obs).goal[:9]
        results[name] = goals
        # SCP 4 dropped by delta between two supports: joint 4 bends concave up by about 2 delta / L
        d = ctrl.params.delta_scp
        assert goals[3] == pytest.approx(2 * d / 0.1, rel=0.05)
        assert goals[2] == pytest.approx(-d / 0.1, rel=0.1) and goals[4] == pytest.approx(-d / 0.1, rel=0.1)
        assert ctrl.status_values()["rule_c"] == 1.0
    assert results["P+BC(C)"][3] > results["P+BC(A)"][3] > results["P+BC(B)"][3] > 0.0


chains = st.lists(st.floats(-0.8, 0.8), min_size=9, max_size=9)
contacts = st.lists(st.booleans(), min_size=10, max_size=10)


@settings(max_examples=60, deadline=None)
@given(theta=chains, contact=contacts, tilt=st.floats(-1.2, 1.2), delta=st.floats(0.0, 1e-3))
def test_backbone_keeps_every_segment_at_link_length(
    theta: list[float], contact: list[bool], tilt: float, delta: float
) -> None:
    scps = backbone.initial_scps(np.asarray(theta), L)
    down = backbone.gravity_down(0.0, tilt)
    c = np.asarray(contact)
    angles = np.asarray(theta)
    for _ in range(5):
        scps, _moves = backbone.step(scps, c, angles, down, L, delta=delta, advance=2e-4)
        angles = backbone.joint_angles(scps)
        lengths = np.hypot(*np.diff(scps, axis=0).T)
        assert lengths == pytest.approx(L, abs=1e-12)
        assert np.all(np.isfinite(angles))


def _replace_along_on_arrays(spline: backbone.Spline, lengths: np.ndarray, advance: float) -> np.ndarray:
    """Step 4 written with numpy on the whole remaining path per link: the reference for the float walk."""
    knots = spline.points
    head_dir = -backbone._unit(spline.tangent_at_knot(0))
    tail_dir = backbone._unit(spline.tangent_at_knot(len(knots) - 1))
    head = knots[0] + advance * head_dir
    body = spline.sample()
    tail = knots[-1] + np.outer(np.linspace(0.0, float(np.sum(lengths)) + abs(advance) + 1e-6, 8)[1:], tail_dir)
    ahead = body if advance >= 0.0 else body[(body - knots[0]) @ head_dir < advance]
    path = np.vstack([head[None, :], ahead, tail])
    out = [head]
    start = 0
    for length in lengths:
        p = out[-1]
        d = np.hypot(*(path[start + 1 :] - p).T)
        j = start + 1 + int(np.flatnonzero(d >= length)[0])
        a, ab = path[j - 1], path[j] - path[j - 1]
        qa, qb, qc = ab @ ab, 2.0 * ab @ (a - p), (a - p) @ (a - p) - length**2
        frac = float(np.clip((-qb + math.sqrt(max(qb * qb - 4 * qa * qc, 0.0))) / (2 * qa), 0.0, 1.0))
        point = a + frac * ab
        out.append(p + length * (point - p) / np.hypot(*(point - p)))
        start = j - 1
    return np.array(out)


@settings(max_examples=80, deadline=None)
@given(theta=chains, advance=st.floats(-0.02, 0.02))
def test_replace_along_walks_the_curve_as_the_array_reference(theta: list[float], advance: float) -> None:
    spline = backbone.fit_spline(backbone.initial_scps(np.asarray(theta), L))
    got = backbone.replace_along(spline, L, advance)
    np.testing.assert_allclose(got, _replace_along_on_arrays(spline, L, advance), rtol=0, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(theta=chains, noise=st.floats(0.0, 0.01))
def test_fit_spline_is_scipys_natural_cubic_spline(theta: list[float], noise: float) -> None:
    from scipy.interpolate import CubicSpline

    scps = backbone.initial_scps(np.asarray(theta), L)
    scps[1:-1] += noise * np.sin(np.arange(9 * 2)).reshape(9, 2)  # knots off the links' ends, too
    spline = backbone.fit_spline(scps)
    ref = CubicSpline(spline.u, scps, bc_type="natural")
    np.testing.assert_allclose(spline.m, ref(spline.u, 2), rtol=0, atol=1e-9)
    per = 24
    tau = np.concatenate([spline.u[i] + np.arange(per) / per * (spline.u[i + 1] - spline.u[i]) for i in range(10)])
    np.testing.assert_allclose(spline.sample(per), np.vstack([ref(tau), scps[-1:]]), rtol=0, atol=1e-12)
