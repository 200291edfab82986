"""Terrain reaction forces on the passive wheels from tracked kinematics and FSR forces (S3.2)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from snake_analysis.timeline import Frames
from snake_core.config.robot import N_WHEELS
from snake_core.profile import Profile

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

FRICTION_DEAD_BAND = 0.002  # m/s: below this, static friction is unpredictable and taken as zero (S3.2)
MAX_THETA_RM = math.radians(85.0)  # near-singular F/cos(theta_RM) above this is rejected (S3.2)
SMOOTHING_WINDOW = 0.11  # s, moving average of the reaction forces (S3.2)


class ForcesError(Exception):
    """The inputs to the reaction-force reconstruction have inconsistent shapes."""


@dataclass(frozen=True)
class ReactionForces:
    """Per frame and wheel (columns = wheels 1..10); x forward, z up, N; NaN where unknown or rejected."""

    fx: FloatArray  # N, smoothed (0.11 s) horizontal component; + is propulsion (S4.1)
    fz: FloatArray  # N, smoothed vertical component
    fx_raw: FloatArray  # N, before smoothing
    fz_raw: FloatArray
    normal: FloatArray  # N, normal force magnitude N
    theta_rm: FloatArray  # rad, angle between the reconstructed and the measured force
    rejected: BoolArray  # theta_RM > 85 deg (S3.2)
    contact: BoolArray  # measured F > 0
    slope: FloatArray  # rad, beta of the surface at the contact (reference) point
    distance: FloatArray  # m, wheel centre to the closest terrain point

    @property
    def magnitude(self) -> FloatArray:
        mag: FloatArray = np.hypot(self.fx, self.fz)
        return mag


def moving_average(values: FloatArray, window: int) -> FloatArray:
    """Centred moving average along axis 0 over ``window`` frames, ignoring NaN (NaN where none is finite)."""
    if window <= 1:
        return values.copy()
    ok = np.isfinite(values)
    v = np.where(ok, values, 0.0)
    pad_lo, pad_hi = window // 2, window - 1 - window // 2
    zeros = np.zeros((1, *values.shape[1:]))
    cs = np.concatenate([zeros, np.cumsum(v, axis=0)])
    cn = np.concatenate([zeros, np.cumsum(ok, axis=0)])
    n = values.shape[0]
    hi = np.clip(np.arange(n) + pad_hi + 1, 0, n)
    lo = np.clip(np.arange(n) - pad_lo, 0, n)
    total = cs[hi] - cs[lo]
    count = cn[hi] - cn[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        out: FloatArray = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    return out


def wheel_link_pitch(frames: Frames) -> FloatArray:
    """Pitch of the link carrying each wheel: wheel k sits on link k-1 (docs/conventions.md)."""
    if frames.has.get("pitches") and np.isfinite(frames.pitch[:, :N_WHEELS]).any():
        out: FloatArray = frames.pitch[:, :N_WHEELS].copy()
        return out
    # Without /link_pitches, link k-1 runs from wheel k to wheel k+1 (P_{k-1} to P_k).
    x, z = frames.wheel_x, frames.wheel_z
    phi = np.full((frames.n, N_WHEELS), np.nan)
    phi[:, : N_WHEELS - 1] = np.arctan2(z[:, :-1] - z[:, 1:], x[:, :-1] - x[:, 1:])
    # link 9 ends at joint 10, which is not tracked: theta_9 = phi_8 - phi_9 gives it from the encoder
    theta9 = frames.position[:, 8]
    phi[:, 9] = np.where(np.isfinite(theta9), phi[:, 8] - theta9, phi[:, 8])
    return phi


def reaction_forces(frames: Frames, profile: Profile, friction: float) -> ReactionForces:
    """Reconstruct the total terrain reaction on every wheel in every frame (S3.2)."""
    cx, cz = frames.wheel_x, frames.wheel_z
    if cx.shape != frames.force.shape:
        raise ForcesError(f"tracking has {cx.shape[1]} wheels but forces have {frames.force.shape[1]}")
    near = profile.closest(cx, cz)
    with np.errstate(invalid="ignore", divide="ignore"):
        # normal: from the contact (reference) point to the wheel centre
        nx = (cx - near.x) / near.distance
        nz = (cz - near.z) / near.distance
        vx = np.gradient(cx, frames.dt, axis=0) if frames.n > 1 else np.zeros_like(cx)
        vz = np.gradient(cz, frames.dt, axis=0) if frames.n > 1 else np.zeros_like(cz)
        # tangent: the normal turned clockwise, so on flat ground it points +x
        tx, tz = nz, -nx
        v_t = vx * tx + vz * tz
        sliding = np.abs(v_t) >= FRICTION_DEAD_BAND
        sign = np.where(sliding, -np.sign(v_t), 0.0)
        # direction of the total reaction per unit normal force: N n + mu N f
        dx = nx + friction * sign * tx
        dz = nz + friction * sign * tz
        phi = wheel_link_pitch(frames)
        # the FSR's axis: normal to the link, pointing from the wheel toward the link (S1.4)
        mx, mz = -np.sin(phi), np.cos(phi)
        along = dx * mx + dz * mz  # F = N * along
        cos_rm = along / np.hypot(dx, dz)
        theta_rm = np.arccos(np.clip(cos_rm, -1.0, 1.0))
        force = frames.force
        contact = force > 0
        rejected = contact & (theta_rm > MAX_THETA_RM)
        normal = np.where(contact, force / along, 0.0)
        normal = np.where(rejected | ~np.isfinite(force), np.nan, normal)
        fx_raw = normal * dx
        fz_raw = normal * dz
        # a zero reading is zero force whatever the geometry (S3.2)
        fx_raw = np.where(force == 0, 0.0, fx_raw)
        fz_raw = np.where(force == 0, 0.0, fz_raw)
    window = max(1, round(SMOOTHING_WINDOW / frames.dt))
    if window % 2 == 0:
        window += 1  # centred window
    return ReactionForces(
        fx=moving_average(fx_raw, window),
        fz=moving_average(fz_raw, window),
        fx_raw=fx_raw,
        fz_raw=fz_raw,
        normal=normal,
        theta_rm=theta_rm,
        rejected=rejected,
        contact=contact,
        slope=near.slope,
        distance=near.distance,
    )
