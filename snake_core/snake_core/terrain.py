"""The trackway profile in the x-z plane: ground, main bump, extra bump and plate, per case."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from snake_core.config.trackway import CaseConfig, TerrainConfig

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
class ClosestPoints:
    """Closest terrain points to query points, with the distance and the surface slope there."""

    x: FloatArray
    z: FloatArray
    distance: FloatArray
    slope: FloatArray  # rad, beta: atan of dz/dx of the surface, negative for downhills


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
        self._tree = cKDTree(np.stack([self._x, self._z], axis=1))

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

    def closest(self, px: FloatArray, pz: FloatArray) -> ClosestPoints:
        """Closest points of the profile to each (px, pz), refined onto the polyline's segments."""
        qx = np.atleast_1d(np.asarray(px, dtype=float))
        qz = np.atleast_1d(np.asarray(pz, dtype=float))
        _, idx = self._tree.query(np.stack([qx, qz], axis=1))
        idx = np.asarray(idx)
        best_x = self._x[idx].copy()
        best_z = self._z[idx].copy()
        best_d = np.hypot(qx - best_x, qz - best_z)
        best_seg = np.clip(idx, 0, self._x.size - 2)
        for offset in (-1, 0):
            a = np.clip(idx + offset, 0, self._x.size - 2)
            ax, az = self._x[a], self._z[a]
            dx, dz = self._x[a + 1] - ax, self._z[a + 1] - az
            t = np.clip(((qx - ax) * dx + (qz - az) * dz) / (dx * dx + dz * dz), 0.0, 1.0)
            cx, cz = ax + t * dx, az + t * dz
            d = np.hypot(qx - cx, qz - cz)
            better = d < best_d
            best_x = np.where(better, cx, best_x)
            best_z = np.where(better, cz, best_z)
            best_d = np.where(better, d, best_d)
            best_seg = np.where(better, a, best_seg)
        slope = np.arctan2(self._z[best_seg + 1] - self._z[best_seg], self._x[best_seg + 1] - self._x[best_seg])
        return ClosestPoints(best_x, best_z, best_d, slope)
