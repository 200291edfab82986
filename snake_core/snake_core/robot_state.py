"""The robot's pose for TF: the base from tracked wheel centres and the joint angles, and a small TF buffer."""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from snake_core.kinematics import chain_points
from snake_core.urdf import Transform, quat_mul

FloatArray = NDArray[np.float64]
Quat = tuple[float, float, float, float]
Vec = tuple[float, float, float]
# The arms' drops are settled when a fit moves none by more than this (m): a hundredth of TF's 1 mm
# agreement with the twin (test_robot_state_bag), a fifteenth of what one encoder tick (4096 per turn)
# moves a wheel 0.1 m from its joint (0.15 mm).
DROP_SETTLED = 1e-5


class RobotStateError(Exception):
    """Too few tracked points for a pose, or a frame the buffer cannot reach."""


def tracked_chain_points(theta: ArrayLike, lengths: ArrayLike) -> FloatArray:
    """The tracked points (wheels 1..10, then the active wheel) with the head at the origin and phi_0 = 0.

    phi_k = phi_0 - sum_{j<=k} theta_j (theta_j = phi_{j-1} - phi_j, docs/conventions.md).
    """
    th = np.asarray(theta, dtype=float)
    phi = np.concatenate([[0.0], -np.cumsum(th)])
    points = chain_points((0.0, 0.0), phi, lengths)
    # P_0..P_9 are wheels 1..10, P_10 is joint 10 (the untracked tail wheel), P_11 the active wheel
    return np.vstack([points[:10], points[11:12]])


def fit_base_and_arms(
    theta: ArrayLike,
    lengths: ArrayLike,
    x: ArrayLike,
    z: ArrayLike,
    travel: float,
    iterations: int = 10,
    initial: ArrayLike | None = None,
) -> tuple[float, float, float, FloatArray]:
    """The base (as fit_base) and how far each wheel 1..10 hangs on its arm (S1.4), 0..``travel`` m.

    An unloaded wheel hangs below its joint along its link's normal; the tracking sees the wheel. The
    drop of each is the tracked point's offset from its joint along -normal, clipped to the arm's
    travel; the base is fitted again to the joints shifted by those drops, until the drops settle
    (within DROP_SETTLED) or ``iterations`` fits. The iteration converges linearly (each fit removes
    about 40 % of the drops' error), so ``initial``, the previous sample's drops, saves most fits.
    """
    # Eleven points: the chain, the normals and the rigid fit are written out on floats, since numpy's
    # per-call cost would be most of the work (the TF stream fits at the tracking's 60 Hz).
    th = np.asarray(theta, dtype=float).tolist()
    ls = np.asarray(lengths, dtype=float).tolist()
    if len(ls) != len(th) + 1:
        raise RobotStateError(f"{len(ls)} link lengths for {len(th)} joint angles (expected one more)")
    phi = [0.0]  # pitches of links 0..10 with phi_0 = 0: phi_k = phi_0 - sum_{j<=k} theta_j
    for t in th:
        phi.append(phi[-1] - t)
    jx, jz = [0.0], [0.0]  # chain_points: P_0 the head wheel, P_k joint k, then the active wheel
    for length, angle in zip(ls, phi, strict=True):
        jx.append(jx[-1] - length * math.cos(angle))
        jz.append(jz[-1] - length * math.sin(angle))
    mx, mz = jx[:10] + jx[11:12], jz[:10] + jz[11:12]  # as tracked_chain_points
    nxs = [-math.sin(a) for a in phi[:10]]  # the normal of link k, along which wheel k+1 hangs
    nzs = [math.cos(a) for a in phi[:10]]
    sx, sz = np.asarray(x, dtype=float).tolist(), np.asarray(z, dtype=float).tolist()
    if len(sx) != len(mx) or len(sz) != len(mx):
        raise RobotStateError(f"{len(sx)} tracked points, expected {len(mx)} (wheels 1..10, active wheel)")
    used = [k for k in range(len(mx)) if math.isfinite(sx[k]) and math.isfinite(sz[k])]
    if len(used) < 2:
        raise RobotStateError(f"only {len(used)} tracked point(s) are finite; a pose needs two")
    inv = 1.0 / len(used)
    cbx, cbz = sum(sx[k] for k in used) * inv, sum(sz[k] for k in used) * inv
    # The fit's sums split into a part fixed by the shape and the tracking and a part linear in the
    # drops (the tracked side is centred, so the model's centroid drops out of cross and dot), and
    # each wheel's offset along its turned normal is rotation-invariant in the model's terms: each fit
    # is then three ten-term sums and one pass over the wheels.
    hang = [k for k in used if k < 10]
    mcx, mcz = sum(mx[k] for k in used) * inv, sum(mz[k] for k in used) * inv
    ex = {k: sx[k] - cbx for k in used}
    ez = {k: sz[k] - cbz for k in used}
    cross0 = sum(mx[k] * ez[k] - mz[k] * ex[k] for k in used)
    dot0 = sum(mx[k] * ex[k] + mz[k] * ez[k] for k in used)
    across = [
        (k, nxs[k] * inv, nzs[k] * inv, nxs[k] * ez[k] - nzs[k] * ex[k], nxs[k] * ex[k] + nzs[k] * ez[k]) for k in hang
    ]
    wheel = [
        (
            sx[k] * nxs[k] + sz[k] * nzs[k],
            sz[k] * nxs[k] - sx[k] * nzs[k],
            nxs[k],
            nzs[k],
            mx[k] * nxs[k] + mz[k] * nzs[k],
        )
        for k in range(10)
    ]
    start = [0.0] * 10 if initial is None else np.clip(np.asarray(initial, dtype=float), 0.0, travel).tolist()
    drops: list[float] = [float(v) for v in start]
    bx = bz = b_phi = 0.0
    for _ in range(max(iterations, 1)):
        cax, caz, cross, dot = mcx, mcz, cross0, dot0
        for k, nxi, nzi, a_k, b_k in across:  # the joints shifted along -normal by their drops
            d = drops[k]
            cax -= d * nxi
            caz -= d * nzi
            cross -= d * a_k
            dot -= d * b_k
        b_phi = math.atan2(cross, dot)
        c, s = math.cos(b_phi), math.sin(b_phi)
        bx, bz = cbx - (c * cax - s * caz), cbz - (s * cax + c * caz)
        new = []
        for p_k, q_k, nx_k, nz_k, m_k in wheel:
            # the tracked point's offset from its joint along the link's normal, both turned by the fit
            off = c * (p_k - bx * nx_k - bz * nz_k) + s * (q_k + bx * nz_k - bz * nx_k) - m_k
            d = 0.0 if math.isnan(off) else -off  # an untracked wheel (NaN) hangs at rest
            new.append(min(max(d, 0.0), travel))
        settled = all(abs(a - b) <= DROP_SETTLED for a, b in zip(new, drops, strict=True))
        drops = new
        if settled:  # the fit just made was with these drops: one more would repeat it
            break
    return bx, bz, b_phi, np.array(drops)


def fit_base(
    theta: ArrayLike, lengths: ArrayLike, x: ArrayLike, z: ArrayLike, shift: FloatArray | None = None
) -> tuple[float, float, float]:
    """Head wheel (x, z) and head pitch phi_0 that best lay the chain of ``theta`` on the tracked points.

    Least squares over every finite tracked point (a planar rigid fit, closed form): with exact joint
    angles it returns the true pose; with encoder-quantised ones it spreads their error over the body.
    """
    model = tracked_chain_points(theta, lengths)
    if shift is not None:
        model = model + shift  # where each tracked point sits relative to its joint, in the phi_0 = 0 frame
    seen = _seen(x, z)
    return _rigid_fit(model, seen, _usable(seen, model))


def _seen(x: ArrayLike, z: ArrayLike) -> FloatArray:
    return np.column_stack([np.asarray(x, dtype=float), np.asarray(z, dtype=float)])


def _usable(seen: FloatArray, model: FloatArray) -> NDArray[np.bool_]:
    """The finite tracked points; raises when there are too few for a pose."""
    if seen.shape != model.shape:
        raise RobotStateError(f"{seen.shape[0]} tracked points, expected {model.shape[0]} (wheels 1..10, active wheel)")
    ok: NDArray[np.bool_] = np.all(np.isfinite(seen), axis=1)
    if ok.sum() < 2:
        raise RobotStateError(f"only {int(ok.sum())} tracked point(s) are finite; a pose needs two")
    return ok


def _rigid_fit(model: FloatArray, seen: FloatArray, ok: NDArray[np.bool_]) -> tuple[float, float, float]:
    a, b = model[ok], seen[ok]
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    da, db = a - ca, b - cb
    angle = math.atan2(float(np.sum(da[:, 0] * db[:, 1] - da[:, 1] * db[:, 0])), float(np.sum(da * db)))
    c, s = math.cos(angle), math.sin(angle)
    head = cb - np.array([c * ca[0] - s * ca[1], s * ca[0] + c * ca[1]])
    return float(head[0]), float(head[1]), angle


# ----- a TF buffer (tf2's lookup: compose edges, interpolate each in time) ---------------------------


def _slerp(a: Quat, b: Quat, u: float) -> Quat:
    dot = sum(p * q for p, q in zip(a, b, strict=True))
    if dot < 0.0:
        b, dot = (-b[0], -b[1], -b[2], -b[3]), -dot
    if dot > 0.9995:
        out = [p + u * (q - p) for p, q in zip(a, b, strict=True)]
    else:
        w = math.acos(min(dot, 1.0))
        sa, sb = math.sin((1 - u) * w) / math.sin(w), math.sin(u * w) / math.sin(w)
        out = [sa * p + sb * q for p, q in zip(a, b, strict=True)]
    n = math.sqrt(sum(v * v for v in out))
    return (out[0] / n, out[1] / n, out[2] / n, out[3] / n)


def rotate(q: Quat, v: Vec) -> Vec:
    x, y, z, w = q
    cx, cy, cz = y * v[2] - z * v[1], z * v[0] - x * v[2], x * v[1] - y * v[0]
    ccx, ccy, ccz = y * cz - z * cy, z * cx - x * cz, x * cy - y * cx
    return v[0] + 2 * (w * cx + ccx), v[1] + 2 * (w * cy + ccy), v[2] + 2 * (w * cz + ccz)


@dataclass(frozen=True)
class Pose:
    translation: Vec
    rotation: Quat

    def then(self, other: Pose) -> Pose:
        """This pose followed by ``other`` expressed in this pose's frame."""
        t = rotate(self.rotation, other.translation)
        return Pose(
            (self.translation[0] + t[0], self.translation[1] + t[1], self.translation[2] + t[2]),
            quat_mul(self.rotation, other.rotation),
        )


class TfBuffer:
    """Stamped parent->child edges from /tf and /tf_static; ``lookup`` walks from a frame up to a root.

    Like tf2: a dynamic edge is interpolated between its two samples around the time asked for
    (linear translation, slerp rotation) and is not extrapolated beyond its samples.
    """

    def __init__(self) -> None:
        self.static: dict[str, tuple[str, Pose]] = {}
        self.dynamic: dict[str, tuple[str, list[float], list[Pose]]] = {}

    def add(self, stamp: float, transforms: Iterable[Transform], *, static: bool = False) -> None:
        for tr in transforms:
            pose = Pose(tr.translation, tr.rotation)
            if static:
                self.static[tr.child] = (tr.parent, pose)
                continue
            parent, stamps, poses = self.dynamic.setdefault(tr.child, (tr.parent, [], []))
            if parent != tr.parent:
                raise RobotStateError(f"frame {tr.child} has two parents, {parent} and {tr.parent}")
            i = bisect.bisect_right(stamps, stamp)
            stamps.insert(i, stamp)
            poses.insert(i, pose)

    def _edge(self, child: str, stamp: float, tolerance: float) -> tuple[str, Pose]:
        if child in self.static:
            return self.static[child]
        if child not in self.dynamic:
            raise RobotStateError(f"no transform to frame {child!r}")
        parent, stamps, poses = self.dynamic[child]
        i = bisect.bisect_left(stamps, stamp)
        if i < len(stamps) and abs(stamps[i] - stamp) <= tolerance:
            return parent, poses[i]
        if i > 0 and abs(stamps[i - 1] - stamp) <= tolerance:
            return parent, poses[i - 1]
        if i == 0 or i == len(stamps):
            raise RobotStateError(f"frame {child!r} has no samples around t = {stamp:.4f} s (extrapolation)")
        t0, t1 = stamps[i - 1], stamps[i]
        u = (stamp - t0) / (t1 - t0)
        a, b = poses[i - 1], poses[i]
        tr = tuple(p + u * (q - p) for p, q in zip(a.translation, b.translation, strict=True))
        return parent, Pose((tr[0], tr[1], tr[2]), _slerp(a.rotation, b.rotation, u))

    def lookup(self, root: str, frame: str, stamp: float, tolerance: float = 1e-6) -> Pose:
        """The pose of ``frame`` in ``root`` at ``stamp``."""
        chain: list[Pose] = []
        current = frame
        for _ in range(1000):
            if current == root:
                pose = Pose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
                for p in reversed(chain):
                    pose = pose.then(p)
                return pose
            parent, edge = self._edge(current, stamp, tolerance)
            chain.append(edge)
            current = parent
        raise RobotStateError(f"frame {frame!r} does not reach {root!r}")

    def frames(self) -> Sequence[str]:
        return sorted({*self.static, *self.dynamic})


@dataclass(frozen=True)
class BasePose:
    """trackway -> base_link at a tracking sample: head wheel (x, z), pitch phi_0, and wheels 1..10's arm drops."""

    stamp: float
    x: float
    z: float
    phi0: float
    arms: tuple[float, ...]


class BasePoseEstimator:
    """The base pose at each tracking sample, fitted with the joint angles interpolated to its stamp.

    Tracking and joint states arrive on their own topics at their own rates (60 Hz and 100 Hz on the
    twin); a tracking sample waits until a joint state at or after its stamp is in, so the angles are
    interpolated, never extrapolated. At most ``history`` samples of each are kept.
    """

    def __init__(
        self, joints: Sequence[str], lengths: Sequence[float], travel: float = 0.0, *, history: int = 50
    ) -> None:
        self.joints = tuple(joints)
        self.lengths = tuple(lengths)
        self.travel = travel
        self.history = history
        self.stamps: list[float] = []
        self.angles: list[FloatArray] = []
        self.pending: list[tuple[float, FloatArray, FloatArray]] = []
        self.dropped = 0
        self._drops: FloatArray | None = None  # the last fit's arm drops: the next fit starts there

    def add_joints(self, stamp: float, positions: dict[str, float]) -> list[BasePose]:
        """Record one joint state; returns the base poses that became ready."""
        if not all(n in positions for n in self.joints):
            return []  # a silent servo: no full shape to lay on the tracked points
        if self.stamps and stamp <= self.stamps[-1]:
            return []
        self.stamps.append(stamp)
        self.angles.append(np.array([positions[n] for n in self.joints]))
        if len(self.stamps) > self.history:
            del self.stamps[0], self.angles[0]
        return self._ready()

    def add_track(self, stamp: float, x: ArrayLike, z: ArrayLike) -> list[BasePose]:
        self.pending.append((stamp, np.asarray(x, dtype=float), np.asarray(z, dtype=float)))
        return self._ready()

    def angles_at(self, stamp: float) -> FloatArray | None:
        if not self.stamps:
            return None
        i = bisect.bisect_left(self.stamps, stamp)
        if i < len(self.stamps) and self.stamps[i] == stamp:
            return self.angles[i]
        if i == 0:
            return self.angles[0]
        if i == len(self.stamps):
            return self.angles[-1]
        t0, t1 = self.stamps[i - 1], self.stamps[i]
        u = (stamp - t0) / (t1 - t0)
        out: FloatArray = self.angles[i - 1] + u * (self.angles[i] - self.angles[i - 1])
        return out

    def _ready(self) -> list[BasePose]:
        out = []
        newest = self.stamps[-1] if self.stamps else math.inf
        keep = []
        for stamp, x, z in self.pending:
            theta = self.angles_at(stamp)
            if theta is None or stamp > newest:
                keep.append((stamp, x, z))
                continue
            try:
                bx, bz, phi0, drops = fit_base_and_arms(theta, self.lengths, x, z, self.travel, initial=self._drops)
                self._drops = drops
                out.append(BasePose(stamp, bx, bz, phi0, tuple(float(d) for d in drops)))
            except RobotStateError:
                self.dropped += 1
        self.pending = keep[-self.history :]
        return out
