"""Eq. 1-5 of Section 2.2 as pure functions, indexed from the head (array index 0 = joint 1)."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

GravityPitch = Literal["link_j", "paper_j+1"]

# a tick landing on nT in floating point must count as period n, not n-1
_PERIOD_EPS = 1e-9


def period_index(t_rel: float, period: float) -> int:
    """n of Eq. 1: the number of whole periods since the start."""
    return math.floor(t_rel / period + _PERIOD_EPS) if t_rel > 0.0 else 0


def eq1(t_rel: float, n: int, period: float, snapshot: FloatArray) -> FloatArray:
    """Eq. 1: theta_i(t) for i >= 2 from the angles theta(nT) sampled at the start of period n.

    Index 0 of the result is theta_1(nT) unchanged; the head has its own law (Eq. 2 or 3).
    """
    w = (t_rel - n * period) / period
    out = snapshot.copy()
    out[1:] = snapshot[:-1] * w + snapshot[1:] * (1.0 - w)
    return out


def eq1_rate(period: float, snapshot: FloatArray) -> FloatArray:
    """d/dt of Eq. 1 within a period (index 0 is 0): the theta_{i,w} term of Eq. 5."""
    rate = np.zeros_like(snapshot)
    rate[1:] = (snapshot[:-1] - snapshot[1:]) / period
    return rate


def eq2(t_rel: float, period: float, theta1_0: float) -> float:
    """Eq. 2: the head joint decays linearly from theta_1(0) to zero over one period and stays there."""
    return theta1_0 * (period - t_rel) / period if t_rel < period else 0.0


def eq3(force1: float, gain: float, target: float, max_error: float) -> float:
    """Eq. 3: d(theta_1)/dt from the head wheel's force, the speed saturating beyond max_error."""
    error = force1 - target
    if abs(error) < max_error:
        return gain * error
    return gain * max_error * math.copysign(1.0, error)


def eq4(theta: FloatArray, n: int, head_current: float, kp: float) -> FloatArray:
    """Eq. 4: currents of joints 1..n; the head gets head_current, joint i gets K_P (theta_i - theta_{i-1})."""
    out = np.empty(n)
    out[0] = head_current
    out[1:] = kp * (theta[1:n] - theta[: n - 1])
    return out


def eq5_sum(
    i: int,
    torque: FloatArray,
    force: FloatArray,
    pitch: FloatArray,
    weight: FloatArray,
    n_a: int,
    n_p: int,
    gravity_pitch: GravityPitch = "link_j",
) -> float:
    """The sum inside tanh of Eq. 5 for joint ``i`` (1-based).

    ``torque``/``weight`` are joints 1..10 (index j-1), ``force`` wheels 1..10 (index k-1), ``pitch``
    links 0..10 (index = link). The window j = i-n_a .. i+n_p is cut to joints 1..10 and a wheel past
    wheel 10 reads zero. With this numbering wheel j+1 and weight G_j both belong to link j, so
    "link_j" uses cos(phi_j); "paper_j+1" keeps the printed cos(phi_{j+1}), the last link standing in
    for the missing link 11.
    """
    n_joints = torque.size
    n_links = pitch.size
    total = 0.0
    for j in range(max(1, i - n_a), min(n_joints, i + n_p) + 1):
        f = float(force[j]) if j < force.size else 0.0  # F_{j+1} is force[j]
        link = j if gravity_pitch == "link_j" else min(j + 1, n_links - 1)
        total += -float(torque[j - 1]) * (-f + float(weight[j - 1]) * math.cos(float(pitch[link])))
    return total


def eq5_push_rate(total: float, alpha: float, sigma: float) -> float:
    """Eq. 5: the active-pushing speed theta_{i,p} from the sum inside tanh."""
    return sigma * math.tanh(alpha * total)
