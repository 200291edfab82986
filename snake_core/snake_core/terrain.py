"""The trackway profile in the x-z plane: ground, main bump, extra bump and plate, per case."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from snake_core.config.trackway import CaseConfig, TerrainConfig
from snake_core.profile import Closest, Profile

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Bump:
    """A bump standing on the ground from x0 to x1."""

    x0: float
    x1: float
    height: float
    shape: str  # "cap": circular cap; "ellipse": half-ellipse

    @property
    def radius(self) -> float:
        """Radius of the cylinder whose cap this is (cap shape only)."""
        half = (self.x1 - self.x0) / 2.0
        return (half * half + self.height * self.height) / (2.0 * self.height)

    def height_at(self, x: FloatArray) -> FloatArray:
        half = (self.x1 - self.x0) / 2.0
        centre = (self.x0 + self.x1) / 2.0
        u = np.clip(np.abs(x - centre), 0.0, half)
        if self.shape == "cap":
            r = self.radius
            z = np.sqrt(np.maximum(r * r - u * u, 0.0)) - (r - self.height)
        else:
            z = self.height * np.sqrt(np.maximum(1.0 - (u / half) ** 2, 0.0))
        return np.where((x >= self.x0) & (x <= self.x1), np.maximum(z, 0.0), 0.0)


@dataclass(frozen=True)
class Plate:
    """The case-iv plate leaning on the main bump: its underside from the ground edge to the upper edge."""

    x_ground: float  # front edge, on the ground
    x_top: float  # upper edge (x of the underside's end)
    z_top: float
    thickness: float

    @property
    def angle(self) -> float:
        """Rise of the plate toward -x (rad, > 0)."""
        return math.atan2(self.z_top, self.x_ground - self.x_top)

    def height_at(self, x: FloatArray) -> FloatArray:
        """Height of the plate's top surface at x (-inf where there is no plate)."""
        a = self.angle
        c, s = math.cos(a), math.sin(a)
        # top surface: the underside offset by the thickness along its upward normal (s, c)
        x0, z0 = self.x_ground + self.thickness * s, self.thickness * c
        x1, z1 = self.x_top + self.thickness * s, self.z_top + self.thickness * c
        z = z0 + (x0 - x) * math.tan(a)
        return np.where((x >= x1) & (x <= x0), z, np.where((x >= self.x_top) & (x < x1), z1, -np.inf))


def lean_plate(bump: Bump, x_ground: float, length: float, thickness: float) -> Plate:
    """The plate with its front edge on the ground at x_ground, leaning back on the cap bump.

    Rotated down from vertical about its ground edge until it meets the cap: it touches the cap
    tangentially if the tangent point lies within its length, else with its upper edge.
    """
    if x_ground <= bump.x1:
        raise ValueError(f"plate front edge x = {x_ground:g} m is not in front of the bump (x > {bump.x1:g} m)")
    r = bump.radius
    cx, cz = (bump.x0 + bump.x1) / 2.0, bump.height - r
    dx, dz = cx - x_ground, cz
    dist = math.hypot(dx, dz)
    tangent_len = math.sqrt(max(dist * dist - r * r, 0.0))
    if tangent_len <= length:
        # line from (x_ground, 0) tangent to the circle: the direction P->C turned by asin(r / d)
        base = math.atan2(dz, dx)
        a = base - math.asin(r / dist)  # the tangent above the circle
        ux, uz = math.cos(a), math.sin(a)
        return Plate(x_ground, x_ground + length * ux, length * uz, thickness)
    # the upper edge rests on the cap: the point at distance ``length`` from the ground edge on the circle
    # (the upper of the two intersections of two circles)
    a_ = (dist * dist + length * length - r * r) / (2.0 * dist)
    h = math.sqrt(max(length * length - a_ * a_, 0.0))
    mx, mz = x_ground + a_ * dx / dist, a_ * dz / dist
    px, pz = mx - h * dz / dist, mz + h * dx / dist
    qx, qz = mx + h * dz / dist, mz - h * dx / dist
    top = (px, pz) if pz > qz else (qx, qz)
    if top[1] <= 0.0:
        raise ValueError(f"a {length:g} m plate with its edge at x = {x_ground:g} m cannot reach the bump")
    return Plate(x_ground, top[0], top[1], thickness)


# Closest points come from the shared polyline code, also used on bags' own /terrain profiles.
ClosestPoints = Closest


class Terrain:
    """The profile of one case. ``with_plate`` adds the case-iv plate (set-up only)."""

    def __init__(
        self, config: TerrainConfig, case: CaseConfig, *, with_plate: bool = False, resolution: float = 0.0005
    ):
        self.config = config
        self.case = case
        mb = config.main_bump
        self.main_bump = Bump(0.0, mb.length, mb.height, "cap")
        self.bumps = [self.main_bump]
        if case.extra_bump:
            eb = config.extra_bump
            x0 = mb.length + eb.gap
            self.bumps.append(Bump(x0, x0 + eb.length, eb.height, "ellipse"))
        self.plate: Plate | None = None
        if with_plate and case.plate:
            p = config.plate
            self.plate = lean_plate(self.main_bump, p.start, p.length, p.thickness)
        self.x_min = config.ground_start
        self.x_max = config.ground_end
        n = math.ceil((self.x_max - self.x_min) / resolution) + 1
        xs = np.linspace(self.x_min, self.x_max, n)
        self._x = xs
        self._z = self.height(xs)
        self._profile = Profile(self._x, self._z)

    @property
    def finish_x(self) -> float:
        """The end of the trackway's obstacles: the last bump's front edge (S2.1, Fig. 6).

        Beyond it the trackway is flat ground, so a robot whose rearmost part has passed it has
        traversed everything the trackway poses (snake_core.shape.traversed).
        """
        return self.bumps[-1].x1

    def height(self, x: FloatArray | float) -> FloatArray:
        """Surface height above the ground at x."""
        xs = np.atleast_1d(np.asarray(x, dtype=float))
        z = np.zeros_like(xs)
        for bump in self.bumps:
            z = np.maximum(z, bump.height_at(xs))
        if self.plate is not None:
            z = np.maximum(z, self.plate.height_at(xs))
        return z

    def profile(self, step: float = 0.002) -> tuple[FloatArray, FloatArray]:
        """The profile as a polyline (x strictly increasing)."""
        n = math.ceil((self.x_max - self.x_min) / step) + 1
        xs = np.linspace(self.x_min, self.x_max, n)
        return xs, self.height(xs)

    def closest(self, px: FloatArray | float, pz: FloatArray | float) -> Closest:
        """Closest points of the profile to each (px, pz), with the distance and the slope there."""
        return self._profile.closest(
            np.atleast_1d(np.asarray(px, dtype=float)), np.atleast_1d(np.asarray(pz, dtype=float))
        )
