"""The backbone method of Section 2.2.4 (Fig. 5): shape control points, a cubic spline, and re-placed links.

Shape control points (SCPs) are indexed like snake_core.kinematics.chain_points: SCP s is the chain
point P_s, so SCP 0 is wheel 1 (the head tip), SCP s is pitch joint s and carries wheel s+1 for
s <= 9, and SCP 10 is joint 10. The backbone spans links 0..9, the bending body; link 10 (the
active-wheel module) is outside it because joint 10 is held, not bent. Points are (x, z) in a frame
of the controller's own; the world "down" is passed in expressed in that frame.
"""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from snake_core.kinematics import chain_points, link_pitches_from_joints, wrap

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int_]

RULE_NONE = 0  # in contact (or no wheel): not moved
RULE_A = 1  # joint bent past the limit: along the local normal to the concave side, by factor * delta
RULE_B = 2  # suspended section with one contacting end: normal to the chord to that end, downward
RULE_C = 3  # otherwise: straight down (gravity)

_SAMPLES_PER_SPAN = 24
# m: what a placed point may sit off the path by rounding, far above it (1e-16 m) and far below a
# sample step (about 4 mm): points skipped by arc length are then surely within a link's chord
ARC_MARGIN = 1e-9


class BackboneError(Exception):
    """The control points cannot carry the links (degenerate or too short a curve)."""


@dataclass(frozen=True)
class Spline:
    """A natural cubic spline through knots ``points`` at chord-length parameters ``u`` (x and z together)."""

    u: FloatArray
    points: FloatArray
    m: FloatArray  # second derivatives at the knots (zero at both ends)

    def tangent_at_knot(self, s: int) -> FloatArray:
        """d(point)/du at knot ``s`` (pointing toward increasing s, i.e. toward the tail)."""
        u, y, m = self.u, self.points, self.m
        if s < len(u) - 1:
            h = u[s + 1] - u[s]
            d: FloatArray = (y[s + 1] - y[s]) / h - h * (2.0 * m[s] + m[s + 1]) / 6.0
        else:
            h = u[s] - u[s - 1]
            d = (y[s] - y[s - 1]) / h + h * (m[s - 1] + 2.0 * m[s]) / 6.0
        return d

    def sample(self, per_span: int = _SAMPLES_PER_SPAN) -> FloatArray:
        """Points along the curve from knot 0 to the last knot, ``per_span`` per interval, knots included."""
        u, y, m = self.u, self.points, self.m
        h2 = (np.diff(u) ** 2 / 6.0)[:, None]
        # S = a y_i + b y_{i+1} + ((a^3 - a) m_i + (b^3 - b) m_{i+1}) h^2 / 6 per coordinate, at each
        # tau of the span: one product of the (per_span, 4) weights with each span's four terms
        terms = np.stack([y[:-1], y[1:], m[:-1] * h2, m[1:] * h2], axis=1)  # (spans, 4, 2)
        pts = (_weights(per_span) @ terms).reshape(-1, 2)
        out: FloatArray = np.vstack([pts, y[-1:]])
        return out


@functools.lru_cache(maxsize=8)
def _weights(per_span: int) -> FloatArray:
    """The cubic's weights of y_i, y_{i+1}, m_i h^2/6 and m_{i+1} h^2/6 at tau = 0, 1/per_span, ..."""
    tau = np.arange(per_span) / per_span  # [0, 1)
    a, b = 1.0 - tau, tau
    w: FloatArray = np.column_stack([a, b, a**3 - a, b**3 - b])
    w.setflags(write=False)
    return w


def fit_spline(points: FloatArray) -> Spline:
    """Step 3 of Fig. 5(b): the natural cubic spline through the SCPs, parametrised by chord length."""
    pts = np.asarray(points, dtype=float)
    chords = np.hypot(*np.diff(pts, axis=0).T)
    if np.any(chords <= 1e-9):
        raise BackboneError("two shape control points coincide; the backbone curve is undefined")
    u = np.concatenate([[0.0], np.cumsum(chords)])
    n = len(u)
    h = np.diff(u)
    m = np.zeros_like(pts)
    if n > 2:
        # the tridiagonal system of the interior second derivatives (diagonally dominant: the Thomas
        # algorithm needs no pivoting), on floats for both coordinates at once
        hs = h.tolist()
        slope = (np.diff(pts, axis=0) / h[:, None]).tolist()
        rhs = [[6.0 * (slope[i + 1][0] - slope[i][0]), 6.0 * (slope[i + 1][1] - slope[i][1])] for i in range(n - 2)]
        diag = [2.0 * (hs[i] + hs[i + 1]) for i in range(n - 2)]
        for i in range(1, n - 2):
            w = hs[i] / diag[i - 1]
            diag[i] -= w * hs[i]
            rhs[i][0] -= w * rhs[i - 1][0]
            rhs[i][1] -= w * rhs[i - 1][1]
        sol = [[0.0, 0.0] for _ in range(n - 2)]
        sol[-1] = [rhs[-1][0] / diag[-1], rhs[-1][1] / diag[-1]]
        for i in range(n - 4, -1, -1):
            sol[i] = [
                (rhs[i][0] - hs[i + 1] * sol[i + 1][0]) / diag[i],
                (rhs[i][1] - hs[i + 1] * sol[i + 1][1]) / diag[i],
            ]
        m[1:-1] = sol
    return Spline(u=u, points=pts, m=m)


def initial_scps(theta: FloatArray, lengths: FloatArray) -> FloatArray:
    """Fig. 5(a): SCPs at the link end points by forward kinematics of joint angles 1..N (frame: last link level)."""
    phi = link_pitches_from_joints(0.0, theta)
    pts: FloatArray = chain_points((0.0, 0.0), phi, lengths)
    return pts


def joint_angles(scps: FloatArray) -> FloatArray:
    """Step 5: theta_j = phi_{j-1} - phi_j between adjacent segments (segment k is link k)."""
    d = scps[:-1] - scps[1:]
    phi = np.arctan2(d[:, 1], d[:, 0])
    return np.array([wrap(float(a)) for a in phi[:-1] - phi[1:]])


def segment_pitches(scps: FloatArray) -> FloatArray:
    d = scps[:-1] - scps[1:]
    out: FloatArray = np.arctan2(d[:, 1], d[:, 0])
    return out


def _unit(v: FloatArray) -> FloatArray:
    norm = float(np.hypot(v[0], v[1]))
    if norm <= 0.0:
        raise BackboneError("zero-length direction")
    out: FloatArray = v / norm
    return out


def _left(v: FloatArray) -> FloatArray:
    return np.array([-v[1], v[0]])


@dataclass(frozen=True)
class Moves:
    """Step 2's decision for each SCP: which rule moved it, by what vector."""

    rule: IntArray
    delta: FloatArray  # (n_scp, 2)


def plan_moves(
    scps: FloatArray,
    contact: BoolArray,
    theta: FloatArray,
    down: FloatArray,
    delta: float,
    *,
    max_bend: float = math.radians(60.0),
    bend_factor: float = 3.0,
) -> Moves:
    """Steps 1-2 of Fig. 5(b) for SCPs whose wheel lost contact.

    ``contact`` holds wheels 1..K (SCP k-1 carries wheel k); SCPs beyond wheel K have no sensor and are
    never moved here. ``theta`` holds joint angles 1..N (joint s sits at SCP s). ``down`` is the
    gravity direction in the SCP frame. Sections are runs of consecutive wheels out of contact; a run
    bounded by contact on one side only is "suspended with one end contacting" (rule B), measured
    from that end. Every move is planned from the SCPs as they were, then applied together.
    """
    n_scp = scps.shape[0]
    k_wheels = min(contact.size, n_scp)
    rule = np.zeros(n_scp, dtype=int)
    move = np.zeros((n_scp, 2))
    down_u = _unit(np.asarray(down, dtype=float))
    touching = [bool(contact[s]) for s in range(k_wheels)]
    contacts = [s for s in range(k_wheels) if touching[s]]
    spline: Spline | None = None
    s = 0
    while s < k_wheels:
        if touching[s]:
            s += 1
            continue
        first = s
        while s < k_wheels and not touching[s]:
            s += 1
        last = s - 1
        front = first - 1 if first > 0 else None  # contacting SCP ahead of the run
        back = last + 1 if last + 1 < k_wheels else None  # contacting SCP behind it
        for q in range(first, last + 1):
            bend = abs(float(theta[q - 1])) if 1 <= q <= theta.size else 0.0
            if bend > max_bend:
                if spline is None:
                    spline = fit_spline(scps)
                # concave side: where the curve turns; a straight fit falls back to the joint's sign
                tangent = _unit(spline.tangent_at_knot(q))
                turn = float(tangent[0] * spline.m[q][1] - tangent[1] * spline.m[q][0])
                side = math.copysign(1.0, turn) if abs(turn) > 1e-12 else -math.copysign(1.0, float(theta[q - 1]))
                # left of the head-to-tail tangent is the concave side when the curve turns left (turn > 0)
                rule[q] = RULE_A
                move[q] = bend_factor * delta * side * _left(tangent)
                continue
            if (front is None) != (back is None):
                anchor = front if front is not None else back
                assert anchor is not None
                n_c = abs(q - anchor)
                normal = _left(_unit(scps[anchor] - scps[q]))
                if float(normal @ down_u) < 0.0:
                    normal = -normal
                rule[q] = RULE_B
                move[q] = n_c * delta * normal
            else:
                n_c = min(abs(q - c) for c in contacts) if contacts else 1
                rule[q] = RULE_C
                move[q] = n_c * delta * down_u
    return Moves(rule=rule, delta=move)


def replace_along(spline: Spline, lengths: FloatArray, advance: float) -> FloatArray:
    """Step 4: the head SCP moves ``advance`` forward along the curve; the others follow at link-length chords.

    Both ends of a natural spline have zero curvature, so the curve continues past them as straight
    lines along the end tangents; the head moves onto the front one, and a tail that would run out of
    curve continues on the back one.
    """
    knots = spline.points
    head_dir = -_unit(spline.tangent_at_knot(0))
    tail_dir = _unit(spline.tangent_at_knot(len(knots) - 1))
    head = knots[0] + advance * head_dir
    body = spline.sample()
    reach = float(np.sum(lengths)) + abs(advance) + 1e-6
    tail = knots[-1] + np.outer(np.linspace(0.0, reach, 8)[1:], tail_dir)
    if advance >= 0.0:
        path = np.vstack([head[None, :], body, tail])
    else:
        # a backward step starts on the curve itself: drop samples in front of the new head
        along = (body - knots[0]) @ head_dir
        path = np.vstack([head[None, :], body[along < advance], tail])
    # The walk runs on floats: eleven chords over a few hundred path points, where numpy's per-call cost
    # on the short remainders was most of a P+BC tick.
    px, pz = path[:, 0].tolist(), path[:, 1].tolist()
    # arc length along the path: a chord is never longer than the arc it spans, so the points closer
    # along the path than a link's length (less a margin for rounding) are skipped without a test
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(path[:, 0]), np.diff(path[:, 1])))]).tolist()
    hypot, sqrt, n = math.hypot, math.sqrt, len(px)
    cx, cz = float(head[0]), float(head[1])
    out = [(cx, cz)]
    start = 0
    for length in np.asarray(lengths, dtype=float).tolist():
        # the last point placed lies on segment start..start+1; the first path point at or beyond a
        # chord of ``length`` from it is the one wanted
        reach = arc[start + 1] - hypot(px[start + 1] - cx, pz[start + 1] - cz) + length - ARC_MARGIN
        j = max(bisect.bisect_left(arc, reach, start + 1), start + 1)
        while j < n and hypot(px[j] - cx, pz[j] - cz) < length:
            j += 1
        if j == n:
            raise BackboneError("the backbone curve is too short to carry the links")
        ax, az = px[j - 1], pz[j - 1]
        abx, abz = px[j] - ax, pz[j] - az
        apx, apz = ax - cx, az - cz
        # the chord meets the polyline on segment a-b: solve |a + s (b - a) - p| = length for s
        qa = abx * abx + abz * abz
        qb = 2.0 * (abx * apx + abz * apz)
        qc = apx * apx + apz * apz - length * length
        disc = max(qb * qb - 4.0 * qa * qc, 0.0)
        frac = min(max((-qb + sqrt(disc)) / (2.0 * qa) if qa > 0.0 else 0.0, 0.0), 1.0)
        dx, dz = ax + frac * abx - cx, az + frac * abz - cz
        norm = hypot(dx, dz)
        if norm <= 0.0:
            raise BackboneError("zero-length direction")
        # exact chord length, whatever rounding the polyline step left
        cx, cz = cx + length * (dx / norm), cz + length * (dz / norm)
        out.append((cx, cz))
        start = j - 1
    return np.array(out)


def gravity_down(virtual_pitch: float, world_pitch: float) -> FloatArray:
    """World "down" in the SCP frame, given one link's pitch there and in the world (from the IMU, S1.2)."""
    rot = world_pitch - virtual_pitch  # SCP frame -> world
    return np.array([-math.sin(rot), -math.cos(rot)])


def step(
    scps: FloatArray,
    contact: BoolArray,
    theta: FloatArray,
    down: FloatArray,
    lengths: FloatArray,
    *,
    delta: float,
    advance: float,
    max_bend: float = math.radians(60.0),
    bend_factor: float = 3.0,
) -> tuple[FloatArray, Moves]:
    """One control cycle of Fig. 5(b), steps 1-4; returns the re-placed SCPs and the step-2 moves."""
    moves = plan_moves(scps, contact, theta, down, delta, max_bend=max_bend, bend_factor=bend_factor)
    moved = scps + moves.delta
    spline = fit_spline(moved)
    return replace_along(spline, lengths, advance), moves
