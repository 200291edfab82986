"""Where the robot starts: wheel centres laid along the terrain before it settles (S2.2, Fig. 6(a))."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from snake_core.kinematics import joint_angles_from_pitches, pitches_from_points
from snake_core.terrain import Terrain

FloatArray = NDArray[np.float64]


class PlacementError(Exception):
    """The robot cannot be laid on the terrain as asked."""


def wheel_centre_curve(terrain: Terrain, radius: float, step: float = 0.0005) -> tuple[FloatArray, FloatArray]:
    """Height of a wheel's centre resting on the profile at each x (the profile offset by the radius)."""
    xs = np.arange(terrain.x_min, terrain.x_max + step / 2, step)
    us = np.arange(-radius, radius + step / 2, step)
    zc = np.full(xs.shape, -np.inf)
    for u in us:
        zc = np.maximum(zc, terrain.height(xs + u) + math.sqrt(max(radius * radius - u * u, 0.0)))
    return xs, zc


def _walk(
    xs: FloatArray, zc: FloatArray, start: tuple[float, float], length: float, forward: bool
) -> tuple[float, float]:
    """The first point of the centre curve at chord distance ``length`` from ``start``."""
    d = np.hypot(xs - start[0], zc - start[1])
    side = xs > start[0] if forward else xs < start[0]
    candidates = np.flatnonzero(side & (d >= length))
    if candidates.size == 0:
        raise PlacementError(f"the trackway ends within {length:g} m of x = {start[0]:.3f} m")
    i = int(candidates[0] if forward else candidates[-1])
    return float(xs[i]), float(zc[i])


def lay_on_terrain(
    terrain: Terrain, radius: float, lengths: Sequence[float], anchor_wheel: int, anchor_x: float, lift_angle: float
) -> tuple[FloatArray, FloatArray]:
    """Chain points P_0..P_11 with wheels 1..10 and P_10 resting on the terrain, and the joint angles.

    ``anchor_wheel`` (1-based) is put at x = ``anchor_x``; the others follow at their link lengths.
    Joint 10 is set to ``lift_angle`` (the active wheel lifted, S2.2). Returns (points, theta_1..10).
    """
    xs, zc = wheel_centre_curve(terrain, radius)
    n = len(lengths)  # 11 links, points P_0..P_n
    points = np.zeros((n + 1, 2))
    a = anchor_wheel - 1
    points[a] = anchor_x, float(np.interp(anchor_x, xs, zc))
    for k in range(a - 1, -1, -1):  # forward to the head
        points[k] = _walk(xs, zc, (points[k + 1, 0], points[k + 1, 1]), lengths[k], forward=True)
    for k in range(a + 1, n):  # backward to joint 10
        points[k] = _walk(xs, zc, (points[k - 1, 0], points[k - 1, 1]), lengths[k - 1], forward=False)
    phi = np.empty(n)
    phi[: n - 1] = pitches_from_points(points[:n])
    phi[n - 1] = phi[n - 2] - lift_angle
    points[n] = points[n - 1] - lengths[n - 1] * np.array([math.cos(phi[n - 1]), math.sin(phi[n - 1])])
    return points, joint_angles_from_pitches(phi)


def lay_straight(
    head_x: float, height: float, lengths: Sequence[float], lift_angle: float
) -> tuple[FloatArray, FloatArray]:
    """The straight robot, wheel centres at ``height`` (the radius: on flat ground, S1.3), head wheel at ``head_x``."""
    n = len(lengths)
    points = np.zeros((n + 1, 2))
    points[:, 1] = height
    points[1:n, 0] = head_x - np.cumsum(lengths[: n - 1])
    points[0, 0] = head_x
    theta = np.zeros(n - 1)
    theta[-1] = lift_angle
    phi_last = -lift_angle
    points[n] = points[n - 1] - lengths[n - 1] * np.array([math.cos(phi_last), math.sin(phi_last)])
    return points, theta


def lay_behind_bump(gap: float, radius: float, lengths: Sequence[float]) -> tuple[FloatArray, FloatArray]:
    """S2.2's start of the climb: straight on the ground, head wheel centre ``gap`` behind the bump (x = 0).

    Every joint is straight, joint 10 too: the active wheel rests on the ground beside the tail wheel
    until the climb presses it down by its push angle.
    """
    if gap <= 0:
        raise PlacementError(f"gap {gap:g} m behind the bump is not positive")
    return lay_straight(-gap, radius, lengths, 0.0)
