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
        self.plate: tuple[float, float, float] | None = None
        if with_plate and case.plate:
            p = config.plate
            self.plate = (p.start, p.start + p.length, p.thickness)
        self.x_min = config.ground_start
        self.x_max = config.ground_end
        n = math.ceil((self.x_max - self.x_min) / resolution) + 1
        xs = np.linspace(self.x_min, self.x_max, n)
        self._x = xs
        self._z = self.height(xs)
        self._profile = Profile(self._x, self._z)

    @property
    def finish_x(self) -> float:
        """The finish line: the last bump's front edge plus the margin in config."""
        return self.bumps[-1].x1 + self.config.finish_margin

    def height(self, x: FloatArray | float) -> FloatArray:
        """Surface height above the ground at x."""
        xs = np.atleast_1d(np.asarray(x, dtype=float))
        z = np.zeros_like(xs)
        for bump in self.bumps:
            z = np.maximum(z, bump.height_at(xs))
        if self.plate is not None:
            x0, x1, t = self.plate
            z = np.where((xs >= x0) & (xs <= x1), np.maximum(z, t), z)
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
