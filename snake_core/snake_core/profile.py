"""A terrain profile polyline in the x-z plane: closest points to wheel centres and the surface slope there (S3.1.2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

FloatArray = NDArray[np.float64]

# Densify the polyline so the nearest vertex always lies on a segment adjacent to the true closest point.
MAX_STEP = 0.001  # m


class ProfileError(Exception):
    """The terrain polyline is unusable (fewer than two points, x not increasing, non-finite)."""


@dataclass(frozen=True)
class Closest:
    """Closest terrain points to query points (any shape), the distance and the slope beta (negative downhill)."""

    x: FloatArray
    z: FloatArray
    distance: FloatArray
    slope: FloatArray


class Profile:
    """A terrain polyline in the x-z plane."""

    def __init__(self, x: FloatArray, z: FloatArray) -> None:
        x = np.asarray(x, dtype=float)
        z = np.asarray(z, dtype=float)
        if x.size < 2 or x.size != z.size:
            raise ProfileError(f"the profile needs two or more (x, z) points of equal count, got {x.size}/{z.size}")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(z))):
            raise ProfileError("the profile holds non-finite points")
        if np.any(np.diff(x) <= 0):
            raise ProfileError("the profile's x must be strictly increasing")
        seg = np.hypot(np.diff(x), np.diff(z))
        # segment i in k_i equal pieces: its points x_i + (j / k_i)(x_{i+1} - x_i), j = 1..k_i, all at once
        k = np.maximum(1, np.ceil(seg / MAX_STEP).astype(np.int64))
        i = np.repeat(np.arange(seg.size), k)
        j = np.arange(1, i.size + 1) - np.repeat(np.cumsum(k) - k, k)
        s = j / k[i]
        self.x = np.concatenate([x[:1], x[i] + s * (x[i + 1] - x[i])])
        self.z = np.concatenate([z[:1], z[i] + s * (z[i + 1] - z[i])])
        self._tree = cKDTree(np.stack([self.x, self.z], axis=1))

    def closest(self, px: FloatArray, pz: FloatArray) -> Closest:
        """Closest points on the polyline; NaN queries give NaN results."""
        shape = np.shape(px)
        qx = np.asarray(px, dtype=float).ravel()
        qz = np.asarray(pz, dtype=float).ravel()
        ok = np.isfinite(qx) & np.isfinite(qz)
        out = [np.full(qx.size, np.nan) for _ in range(4)]
        if ok.any():
            ax_, az_ = qx[ok], qz[ok]
            _, idx = self._tree.query(np.stack([ax_, az_], axis=1))
            idx = np.asarray(idx)
            best = (np.full(ax_.size, np.inf), np.zeros(ax_.size), np.zeros(ax_.size), np.zeros(ax_.size, dtype=int))
            bd, bx, bz, bs = best
            for offset in (-1, 0):
                a = np.clip(idx + offset, 0, self.x.size - 2)
                x0, z0 = self.x[a], self.z[a]
                dx, dz = self.x[a + 1] - x0, self.z[a + 1] - z0
                u = np.clip(((ax_ - x0) * dx + (az_ - z0) * dz) / (dx * dx + dz * dz), 0.0, 1.0)
                cx, cz = x0 + u * dx, z0 + u * dz
                d = np.hypot(ax_ - cx, az_ - cz)
                better = d < bd
                bd, bx, bz, bs = (np.where(better, v, w) for v, w in ((d, bd), (cx, bx), (cz, bz), (a, bs)))
            bs = bs.astype(int)
            slope = np.arctan2(self.z[bs + 1] - self.z[bs], self.x[bs + 1] - self.x[bs])
            for arr, val in zip(out, (bx, bz, bd, slope), strict=True):
                arr[ok] = val
        return Closest(*(a.reshape(shape) for a in out))
