"""Planar kinematics of the chain in the x-z plane, in the paper's sign conventions (docs/conventions.md)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def wrap(angle: float) -> float:
    """The angle in (-pi, pi]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def link_pitches_from_joints(phi_last: float, theta: ArrayLike) -> FloatArray:
    """Pitch of links 0..N from the last link's pitch and joint angles theta_1..theta_N.

    theta_j = phi_{j-1} - phi_j, so phi_i = phi_N + sum_{j=i+1}^{N} theta_j (the S1.2 sum).
    """
    th = np.asarray(theta, dtype=float)
    n = th.size
    phi = np.empty(n + 1)
    phi[n] = phi_last
    # cumulative sum from the tail forward
    phi[:n] = phi_last + np.cumsum(th[::-1])[::-1]
    return phi


def link_pitches_from_imu(phi_imu: float, theta: ArrayLike, offset: float) -> FloatArray:
    """S1.2: phi_i = phi_IMU - pi + phi_offset + sum_{j=i+1}^{10} theta_j, for links 0..10."""
    return link_pitches_from_joints(wrap(phi_imu - math.pi + offset), theta)


def imu_pitch_from_link(phi_last: float, offset: float) -> float:
    """The IMU pitch the S1.2 formula inverts: phi_IMU = phi_10 + pi - phi_offset."""
    return wrap(phi_last + math.pi - offset)


def imu_pitch_from_quaternion(w: float, x: float, y: float, z: float) -> float:
    """phi_IMU: elevation, in the x-z plane, of the IMU's z-axis rotated into the world frame."""
    # third column of the rotation matrix of q = the body z-axis in world coordinates
    vx = 2.0 * (x * z + w * y)
    vz = 1.0 - 2.0 * (x * x + y * y)
    return math.atan2(vz, vx)


def quaternion_from_imu_pitch(phi_imu: float) -> tuple[float, float, float, float]:
    """A world-frame orientation (w, x, y, z) whose z-axis has elevation phi_imu in the x-z plane."""
    # rotation by beta about world +y takes +z to (sin beta, 0, cos beta)
    beta = math.pi / 2.0 - phi_imu
    return (math.cos(beta / 2.0), 0.0, math.sin(beta / 2.0), 0.0)


def joint_angles_from_pitches(phi: ArrayLike) -> FloatArray:
    """theta_j = phi_{j-1} - phi_j for j = 1..N."""
    p = np.asarray(phi, dtype=float)
    angles: FloatArray = p[:-1] - p[1:]
    return angles


def chain_points(head: tuple[float, float], phi: ArrayLike, lengths: ArrayLike) -> FloatArray:
    """Points P_0..P_N+1 along the chain, from the head wheel backwards.

    P_0 is the head wheel (wheel 1), P_k (k = 1..N) is pitch joint k, which carries wheel k+1 for
    k <= 9, and P_{N+1} is the active wheel axle. Link k runs from P_k to P_{k+1} with direction
    (cos phi_k, sin phi_k) pointing from its posterior to its anterior end.
    """
    p = np.asarray(phi, dtype=float)
    lengths_arr = np.asarray(lengths, dtype=float)
    steps = -lengths_arr[:, None] * np.stack([np.cos(p), np.sin(p)], axis=1)
    points = np.empty((p.size + 1, 2))
    points[0] = head
    points[1:] = np.asarray(head) + np.cumsum(steps, axis=0)
    return points


def wheel_points(points: FloatArray, n_wheels: int = 10) -> FloatArray:
    """Passive wheel centres 1..n_wheels from chain_points(): wheel k is P_{k-1}."""
    return points[:n_wheels]


def pitches_from_points(points: FloatArray) -> FloatArray:
    """Link pitches from consecutive chain points (inverse of chain_points)."""
    d = points[:-1] - points[1:]
    return np.arctan2(d[:, 1], d[:, 0])
