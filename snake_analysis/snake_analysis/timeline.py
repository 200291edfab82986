"""Resampling every topic onto one uniform timeline at the tracking rate (S2.4: 60 Hz video frames)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from snake_analysis.bag import BagData
from snake_core.config.robot import N_LINKS, N_PITCH, N_WHEELS

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

FRAME_RATE = 60.0  # Hz, the cameras of S2.4
PHASE_RUNNING = 3


class TimelineError(Exception):
    """The bag holds no span of time on which the topics can be aligned."""


def interp_columns(t_new: FloatArray, t: FloatArray, values: FloatArray) -> FloatArray:
    """Linear interpolation of each column; NaN samples are skipped, outside the samples' span is NaN."""
    out = np.full((t_new.size, values.shape[1]), np.nan)
    for c in range(values.shape[1]):
        ok = np.isfinite(values[:, c])
        if ok.sum() == 0:
            continue
        tc, vc = t[ok], values[ok, c]
        if tc.size == 1:
            out[np.isclose(t_new, tc[0]), c] = vc[0]
            continue
        col = np.interp(t_new, tc, vc)
        col[(t_new < tc[0]) | (t_new > tc[-1])] = np.nan
        out[:, c] = col
    return out


def hold_columns(t_new: FloatArray, t: FloatArray, values: NDArray[np.int64]) -> NDArray[np.int64]:
    """Zero-order hold of integer columns (status bits must not be averaged)."""
    idx = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, t.size - 1)
    out: NDArray[np.int64] = values[idx]
    return out


@dataclass
class Frames:
    """All signals on the common timeline; arrays are (frames, column) with NaN where a topic is missing."""

    t: FloatArray  # s
    dt: float  # s, frame duration
    current: FloatArray  # A, joints 1..10
    position: FloatArray  # rad, joints 1..10
    voltage: FloatArray  # V, joints 1..10 (NaN where never read)
    hardware_error: NDArray[np.int64]
    force: FloatArray  # N, wheels 1..10
    pitch: FloatArray  # rad, links 0..10
    wheel_x: FloatArray  # m, wheels 1..10
    wheel_z: FloatArray  # m
    has: dict[str, bool] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(self.t.size)


def _span(bag: BagData) -> tuple[float, float]:
    spans = [s.t for s in (bag.motors, bag.forces, bag.pitches, bag.tracking) if s is not None and s.t.size > 1]
    if not spans:
        raise TimelineError(f"{bag.path}: no topic with two or more samples to build a timeline from")
    start = max(float(s[0]) for s in spans)
    end = min(float(s[-1]) for s in spans)
    if bag.status is not None:
        # Metrics cover the controller's run only (S2.3: a trial starts when the controller starts).
        running = bag.status.t[bag.status.phase == PHASE_RUNNING]
        if running.size > 1:
            start, end = max(start, float(running[0])), min(end, float(running[-1]))
    if end <= start:
        raise TimelineError(f"{bag.path}: the topics' time spans do not overlap ({start:.3f} s > {end:.3f} s)")
    return start, end


def align(bag: BagData, rate: float = FRAME_RATE) -> Frames:
    """Interpolate every topic linearly onto frames at ``rate`` over the span they all cover."""
    start, end = _span(bag)
    n = math.floor((end - start) * rate + 1e-9) + 1
    t = start + np.arange(n) / rate
    empty = {w: np.full((n, w), np.nan) for w in (N_PITCH, N_WHEELS, N_LINKS)}
    has = {"motors": False, "forces": False, "pitches": False, "tracking": False}
    current, position, voltage = empty[N_PITCH], empty[N_PITCH].copy(), empty[N_PITCH].copy()
    errors = np.zeros((n, N_PITCH), dtype=np.int64)
    if bag.motors is not None:
        m = bag.motors
        current = interp_columns(t, m.t, m.current)
        position = interp_columns(t, m.t, m.position)
        voltage = interp_columns(t, m.t, m.voltage)
        errors = hold_columns(t, m.t, m.hardware_error)
        has["motors"] = True
    force = empty[N_WHEELS]
    if bag.forces is not None:
        force = interp_columns(t, bag.forces.t, bag.forces.force)
        has["forces"] = True
    pitch = empty[N_LINKS]
    if bag.pitches is not None:
        # unwrap first so interpolation never crosses the +-pi seam the long way round
        pitch = interp_columns(t, bag.pitches.t, np.unwrap(bag.pitches.pitch, axis=0))
        has["pitches"] = True
    wx, wz = empty[N_WHEELS].copy(), empty[N_WHEELS].copy()
    if bag.tracking is not None:
        wx = interp_columns(t, bag.tracking.t, bag.tracking.x)
        wz = interp_columns(t, bag.tracking.t, bag.tracking.z)
        has["tracking"] = True
    return Frames(t, 1.0 / rate, current, position, voltage, errors, force, pitch, wx, wz, has)
