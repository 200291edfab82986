"""The S3.3 analyses: suspended sections, maximum joint torque, contact slopes moving vs stuck, and their tests."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats as sps

from snake_analysis.forces import ReactionForces, moving_average
from snake_analysis.timeline import Frames
from snake_analysis.trialstats import Fit, fits
from snake_core.config.robot import N_WHEELS

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

HEAD_SPEED_THRESHOLD = 0.003  # m/s: moving vs stuck (S3.3)
HEAD_SMOOTHING = 0.3  # s, window average of the head wheel's x before differentiating (S3.3)
N_CONTROLLED = 9  # pitch joints 1..9 bend; joint 10 lifts the active wheel


class StatsError(Exception):
    """Too little data for a regression or an ANOVA."""


@dataclass(frozen=True)
class Regression:
    """y = slope * x + intercept over pooled frames (scipy.stats.linregress)."""

    slope: float
    intercept: float
    r2: float
    p: float
    dof: int  # n - 2
    n: int
    stderr: float


@dataclass(frozen=True)
class Anova:
    """One-way ANOVA between groups (scipy.stats.f_oneway); dof = (between, within)."""

    f: float
    p: float
    dof_between: int
    dof_within: int
    means: tuple[float, ...]
    counts: tuple[int, ...]


@dataclass(frozen=True)
class FrameStats:
    """Per-frame S3.3 quantities of one trial (NaN where a frame does not qualify)."""

    suspended_links_force: FloatArray  # links in the longest section, criterion 1 (no inner contact)
    end_force_force: FloatArray  # N, sum of F_r,z at its two end wheels
    suspended_links_torque: FloatArray  # criterion 2 (all inner joint torques negative)
    end_force_torque: FloatArray  # N
    max_torque: FloatArray  # N*m, largest (signed) torque among joints 1..9
    nearest_force: FloatArray  # N, F_r,z on the wheel at that joint
    slope_max_force: FloatArray  # rad, beta under the wheel with the largest F_r,z
    slope_steepest: FloatArray  # rad, smallest beta among wheels with F_r > 0
    moving: BoolArray  # head speed > 3 mm/s
    head_speed: FloatArray  # m/s

    @staticmethod
    def concat(items: Sequence[FrameStats]) -> FrameStats:
        """All frames of several trials pooled, as S3.3 pools them."""
        if not items:
            arrays: dict[str, Any] = {f.name: np.zeros(0) for f in fields(FrameStats)}
            arrays["moving"] = np.zeros(0, dtype=bool)
            return FrameStats(**arrays)
        return FrameStats(**{f.name: np.concatenate([getattr(i, f.name) for i in items]) for f in fields(FrameStats)})


def longest_section(suspended_inner: BoolArray, fz: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Longest run of suspended inner wheels bounded by two wheels, per frame.

    ``suspended_inner[:, k-1]`` says wheel k qualifies as an inner wheel of a suspended section. A
    section from wheel a to wheel b (a < b) spans b - a links; every wheel strictly between must
    qualify, and the end wheels must not (so the run is maximal). At least one inner wheel is
    required. Ties go to the most anterior section. Returns (links, F_r,z[a] + F_r,z[b]).
    """
    n = suspended_inner.shape[0]
    links = np.full(n, np.nan)
    ends = np.full(n, np.nan)
    row = np.asarray(suspended_inner, dtype=bool)
    # all frames at once: every (a, b) with at least one wheel between, longest first and, at one
    # length, the most anterior first; a frame takes the first section it has
    # (prefix[:, k] counts the qualifying wheels before wheel index k)
    prefix = np.zeros((n, N_WHEELS + 1), dtype=np.int64)
    np.cumsum(row, axis=1, out=prefix[:, 1:])
    free = np.ones(n, dtype=bool)
    for span in range(N_WHEELS - 1, 1, -1):
        for a in range(N_WHEELS - span):
            b = a + span
            found = free & ~row[:, a] & ~row[:, b] & (prefix[:, b] - prefix[:, a + 1] == span - 1)
            links[found] = span
            ends[found] = fz[found, a] + fz[found, b]
            free &= ~found
    return links, ends


def frame_stats(frames: Frames, rf: ReactionForces, torque_constant: float) -> FrameStats:
    """The S3.3 per-frame quantities of one trial."""
    n = frames.n
    tau = torque_constant * frames.current[:, :N_CONTROLLED]
    # criterion 1: wheel reads no force
    no_contact = np.isfinite(frames.force) & (frames.force <= 0)
    l1, f1 = longest_section(no_contact, rf.fz)
    # criterion 2: wheel k (k >= 2) sits on joint k-1; inner when that joint's torque is negative
    neg = np.zeros((n, N_WHEELS), dtype=bool)
    neg[:, 1:] = np.isfinite(tau) & (tau < 0)
    l2, f2 = longest_section(neg, rf.fz)
    tau_ok = np.isfinite(tau).any(axis=1)
    j = np.argmax(np.where(np.isfinite(tau), tau, -np.inf), axis=1)
    max_tau = np.where(tau_ok, tau[np.arange(n), j], np.nan)
    # joint j (1-based j+1) carries wheel j+2, i.e. column j+1
    near_f = np.where(tau_ok, rf.fz[np.arange(n), np.minimum(j + 1, N_WHEELS - 1)], np.nan)
    fz = np.where(np.isfinite(rf.fz) & (rf.fz > 0), rf.fz, -np.inf)
    has_fz = np.isfinite(fz).any(axis=1)
    imax = np.argmax(fz, axis=1)
    slope_max = np.where(has_fz, rf.slope[np.arange(n), imax], np.nan)
    touching = np.isfinite(rf.magnitude) & (rf.magnitude > 0)
    beta = np.where(touching, rf.slope, np.inf)
    slope_steep = np.where(touching.any(axis=1), np.min(beta, axis=1), np.nan)
    window = max(1, round(HEAD_SMOOTHING / frames.dt))
    head_x = moving_average(frames.wheel_x[:, :1], window)[:, 0]
    speed = np.gradient(head_x, frames.dt) if n > 1 else np.full(n, np.nan)
    moving = np.isfinite(speed) & (speed > HEAD_SPEED_THRESHOLD)
    return FrameStats(l1, f1, l2, f2, max_tau, near_f, slope_max, slope_steep, moving, speed)


def regression(x: FloatArray, y: FloatArray) -> Regression:
    """Linear regression of y on x over the frames where both are finite."""
    ok = np.isfinite(x) & np.isfinite(y)
    xs, ys = np.asarray(x)[ok], np.asarray(y)[ok]
    if xs.size < 3 or np.ptp(xs) == 0:
        raise StatsError(f"a regression needs 3 or more frames with varying x, got {xs.size}")
    res = sps.linregress(xs, ys)
    return Regression(
        float(res.slope),
        float(res.intercept),
        float(res.rvalue) ** 2,
        float(res.pvalue),
        int(xs.size - 2),
        int(xs.size),
        float(res.stderr),
    )


def anova(*groups: FloatArray) -> Anova:
    """One-way ANOVA over the finite values of each group."""
    clean = [np.asarray(g)[np.isfinite(g)] for g in groups]
    if len(clean) < 2 or any(c.size < 2 for c in clean):
        raise StatsError(f"an ANOVA needs 2 or more groups of 2 or more values, got sizes {[c.size for c in clean]}")
    res = sps.f_oneway(*clean)
    total = sum(c.size for c in clean)
    return Anova(
        float(res.statistic),
        float(res.pvalue),
        len(clean) - 1,
        total - len(clean),
        tuple(float(c.mean()) for c in clean),
        tuple(int(c.size) for c in clean),
    )


def ideal_torque(force_z: FloatArray, n_f: int, n_b: int, link_length: float, link_weight: float) -> FloatArray:
    """S3.3's quasi-static three-wheel relation: tau = n_f n_b/(n_f+n_b) L F_z1 - (n_f+n_b)/2 w L."""
    k = n_f * n_b / (n_f + n_b)
    out: FloatArray = k * link_length * np.asarray(force_z, dtype=float) - (n_f + n_b) / 2.0 * link_weight * link_length
    return out


@dataclass(frozen=True)
class StatsSummary:
    """The S3.3 tests on pooled frames (the paper's form) and grouped by trial.

    A test with too little data is None with the reason in notes. ``by_trial`` holds, per test name
    (the keys of TESTS), the frame-pooled OLS, the mixed model and the cluster-robust fit
    (snake_analysis.trialstats); for the moving-vs-stuck tests x is the moving indicator (1 moving,
    0 stuck), so the slope is the difference of the mean slopes, moving minus stuck.
    """

    suspended_force: Regression | None
    suspended_torque: Regression | None
    torque_force: Regression | None
    slope_max_force: Anova | None
    slope_steepest: Anova | None
    notes: tuple[str, ...]
    by_trial: dict[str, list[Fit]] = field(default_factory=dict)


TESTS = (
    "suspended_links_no_contact_vs_end_force",
    "suspended_links_negative_torque_vs_end_force",
    "max_torque_vs_nearest_wheel_force",
    "slope_under_largest_vertical_force_moving_vs_stuck",
    "steepest_slope_in_contact_moving_vs_stuck",
)


def summarize(pooled: FrameStats, trial: NDArray[Any] | None = None) -> StatsSummary:
    """Run the three regressions and two ANOVAs of S3.3; with ``trial`` (one label per frame), also by trial."""
    notes: list[str] = []

    def reg(name: str, x: FloatArray, y: FloatArray) -> Regression | None:
        try:
            return regression(x, y)
        except StatsError as exc:
            notes.append(f"{name}: {exc}")
            return None

    def av(name: str, values: FloatArray) -> Anova | None:
        try:
            return anova(values[pooled.moving], values[~pooled.moving])
        except StatsError as exc:
            notes.append(f"{name}: {exc}")
            return None

    by_trial: dict[str, list[Fit]] = {}
    if trial is not None:
        moving = pooled.moving.astype(float)
        pairs = (
            (pooled.suspended_links_force, pooled.end_force_force),
            (pooled.suspended_links_torque, pooled.end_force_torque),
            (pooled.nearest_force, pooled.max_torque),
            (moving, pooled.slope_max_force),
            (moving, pooled.slope_steepest),
        )
        for name, (x, y) in zip(TESTS, pairs, strict=True):
            found, why = fits(x, y, trial)
            by_trial[name] = found
            notes += [f"{name} by trial: {w}" for w in why if "frames with varying x" not in w]
            notes += [f"{name}, {f.method}: {f.note}" for f in found if f.note]
    return StatsSummary(
        reg("suspended links (no contact) vs end force", pooled.suspended_links_force, pooled.end_force_force),
        reg("suspended links (negative torques) vs end force", pooled.suspended_links_torque, pooled.end_force_torque),
        reg("max torque vs nearest-wheel force", pooled.nearest_force, pooled.max_torque),
        av("slope under the largest vertical force, moving vs stuck", pooled.slope_max_force),
        av("steepest slope in contact, moving vs stuck", pooled.slope_steepest),
        tuple(notes),
        by_trial,
    )


def degrees(x: float) -> float:
    return math.degrees(x)
