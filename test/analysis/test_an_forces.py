"""Terrain reaction forces of S3.2 on a wheel pressing a known slope with a known normal force."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from snake_analysis.forces import moving_average
from snake_analysis.metrics import Constants
from snake_analysis.synth import SyntheticTrial, write_trial
from snake_analysis.trial import load_trial

K = Constants.from_config()
MU = K.friction


def slope_trial(beta: float, normal: float, speed: float, delta: float, omit: tuple[str, ...] = ()) -> SyntheticTrial:
    """Wheel 1 rolls along a straight slope beta at ``speed`` (along the surface, + is +x) and is pressed
    on it with ``normal``; its link is tilted ``delta`` from the surface; the other wheels read zero."""
    n_hat = np.array([-math.sin(beta), math.cos(beta)])
    t_hat = np.array([math.cos(beta), math.sin(beta)])
    phi = beta + delta
    link = np.array([math.cos(phi), math.sin(phi)])
    start = np.array([0.5, 0.5 * math.tan(beta)]) + K.wheel_radius * n_hat

    def wheels(t: float) -> tuple[np.ndarray, np.ndarray]:
        c1 = start + speed * t * t_hat
        pts = c1[None, :] - K.link_length * np.arange(11)[:, None] * link[None, :]
        return pts[:, 0], pts[:, 1]

    # what the FSR reads: the reaction's component normal to the link (S1.4)
    friction_dir = -np.sign(speed) * t_hat if abs(speed) >= 0.002 else np.zeros(2)
    reaction = normal * n_hat + MU * normal * friction_dir
    measured = float(reaction @ np.array([-math.sin(phi), math.cos(phi)]))
    f = np.zeros(10)
    f[0] = measured
    x = np.array([-2.0, 3.0])
    return SyntheticTrial(
        duration=1.0,
        wheels=wheels,
        force=lambda t: f,
        pitch=lambda t: np.full(11, phi),
        terrain=(x, x * math.tan(beta)),
        omit=omit,
    )


@pytest.mark.parametrize("beta_deg", [-35.0, -10.0, 0.0, 20.0])
@pytest.mark.parametrize("speed", [0.02, -0.015])
def test_an_forces_reaction_on_a_known_slope(tmp_path: Path, beta_deg: float, speed: float) -> None:
    beta, normal = math.radians(beta_deg), 4.0
    a = load_trial(write_trial(tmp_path, slope_trial(beta, normal, speed, math.radians(12.0))))
    rf = a.forces
    assert rf is not None
    sign = 1.0 if speed > 0 else -1.0
    # S3.2's decomposition with friction opposing the sliding direction
    fx = -normal * math.sin(beta) - sign * MU * normal * math.cos(beta)
    fz = normal * math.cos(beta) - sign * MU * normal * math.sin(beta)
    np.testing.assert_allclose(rf.fx[:, 0], fx, atol=1e-6)
    np.testing.assert_allclose(rf.fz[:, 0], fz, atol=1e-6)
    np.testing.assert_allclose(rf.normal[:, 0], normal, rtol=1e-6)
    np.testing.assert_allclose(rf.slope[:, 0], beta, atol=1e-9)
    assert np.all(rf.fx[:, 1:] == 0.0)
    # S4.1: the only loaded wheel carries all the propulsion
    assert a.metrics.propulsion == pytest.approx(fx, abs=1e-6)


def test_an_forces_no_friction_inside_the_dead_band(tmp_path: Path) -> None:
    beta, normal = math.radians(-25.0), 3.0
    a = load_trial(write_trial(tmp_path, slope_trial(beta, normal, 0.001, math.radians(5.0))))
    assert a.forces is not None
    np.testing.assert_allclose(a.forces.fx[:, 0], -normal * math.sin(beta), atol=1e-6)
    np.testing.assert_allclose(a.forces.fz[:, 0], normal * math.cos(beta), atol=1e-6)


def test_an_forces_pitch_from_tracking_when_link_pitches_are_missing(tmp_path: Path) -> None:
    beta, normal = math.radians(-30.0), 5.0
    spec = slope_trial(beta, normal, 0.01, math.radians(20.0), omit=("/link_pitches",))
    a = load_trial(write_trial(tmp_path, spec))
    assert a.forces is not None
    np.testing.assert_allclose(a.forces.normal[:, 0], normal, rtol=1e-6)


def test_an_forces_near_singular_samples_are_rejected(tmp_path: Path) -> None:
    # link nearly perpendicular to the surface: theta_RM above 85 deg
    a = load_trial(write_trial(tmp_path, slope_trial(math.radians(-10.0), 4.0, 0.0, math.radians(87.0))))
    rf = a.forces
    assert rf is not None
    assert rf.rejected[:, 0].all()
    assert np.isnan(rf.fx[:, 0]).all() and np.isnan(rf.normal[:, 0]).all()
    assert not rf.rejected[:, 1:].any()


def test_an_forces_theta_rm_just_below_the_limit_is_kept(tmp_path: Path) -> None:
    a = load_trial(write_trial(tmp_path, slope_trial(math.radians(-10.0), 4.0, 0.0, math.radians(83.0))))
    assert a.forces is not None
    assert not a.forces.rejected[:, 0].any()
    np.testing.assert_allclose(a.forces.theta_rm[:, 0], math.radians(83.0), atol=1e-6)
    np.testing.assert_allclose(a.forces.normal[:, 0], 4.0, rtol=1e-6)


def test_an_forces_moving_average_ignores_nan_and_is_centred() -> None:
    v = np.zeros((11, 1))
    v[5] = 7.0
    v[6] = np.nan
    out = moving_average(v, 3)
    np.testing.assert_allclose(out[[4, 5, 6, 7], 0], [7 / 3, 7 / 2, 7 / 2, 0.0])
    assert np.isnan(moving_average(np.full((4, 1), np.nan), 3)).all()
