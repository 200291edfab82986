"""Physical end rules of S2.3 on the body's shape: flipping over, self-collision, traversal (ROS-free).

The robot is the chain of docs/conventions.md in the x-z plane: links 0..10 as rectangles of the
robot's length x body height, wheels as discs of the wheel radius at the joints (wheel k at the
anterior end of link k-1, the tail pair at joint 10). ``snake_bringup.rules`` calls these each tick.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


class ShapeError(Exception):
    """Inputs that do not describe one chain (lengths that disagree)."""


def points_from_wheels(
    wheel_x: ArrayLike, wheel_z: ArrayLike, theta: ArrayLike, lengths: Sequence[float]
) -> FloatArray:
    """Chain points P_0..P_11 from tracked wheels 1..10 (P_0..P_9) and the joint angles of joints 9 and 10.

    Link 9 and the module have no tracked wheel at their posterior ends: their pitches follow from
    link 8's (P_8 -> P_9) and theta_j = phi_{j-1} - phi_j (docs/conventions.md).
    """
    x = np.asarray(wheel_x, dtype=float)
    z = np.asarray(wheel_z, dtype=float)
    th = np.asarray(theta, dtype=float)
    n = len(lengths)
    if x.size != n - 1 or z.size != n - 1 or th.size != n - 1:
        raise ShapeError(f"{x.size} wheels and {th.size} joint angles for a chain of {n} links")
    pts = np.empty((n + 1, 2))
    pts[: n - 1, 0], pts[: n - 1, 1] = x, z
    d = pts[n - 3] - pts[n - 2]
    phi = float(np.arctan2(d[1], d[0]))
    for k in (n - 2, n - 1):  # links 9 and 10: phi_k = phi_{k-1} - theta_k
        phi -= float(th[k - 1])
        pts[k + 1] = pts[k] - lengths[k] * np.array([np.cos(phi), np.sin(phi)])
    return pts


def centre_of_mass(points: FloatArray, masses: Sequence[float]) -> FloatArray:
    """(x, z) of the whole body, each link's mass at its midpoint (as the twin's model puts it)."""
    mid = (points[:-1] + points[1:]) / 2.0
    m = np.asarray(masses, dtype=float)
    if m.size != mid.shape[0]:
        raise ShapeError(f"{m.size} masses for {mid.shape[0]} links")
    out: FloatArray = (m[:, None] * mid).sum(axis=0) / m.sum()
    return out


def flips_over(com_x: float, support_x: ArrayLike) -> bool:
    """The body tips over (pitches about its first or last support) when no support lies on each side of its CoM.

    Statics in the vertical plane: with gravity the only load and the terrain pushing only upward at
    the contacts, the contact forces balance the weight's moment only if the centre of mass lies
    within [min, max] of the contacts' x. Outside it (or with no contact at all) nothing holds the
    body: it rotates about the outermost contact, which is flipping over.
    """
    xs = np.asarray(support_x, dtype=float)
    if xs.size == 0:
        return True
    return bool(com_x < float(xs.min()) or com_x > float(xs.max()))


def _rectangles(points: FloatArray, half_height: float) -> FloatArray:
    """Corners (n, 4, 2), in order, of the rectangles with centre lines P_k-P_{k+1} and the half height."""
    a, b = points[:-1], points[1:]
    d = b - a
    length = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
    n = np.column_stack([-d[:, 1], d[:, 0]]) / length[:, None] * half_height
    return np.stack([a + n, b + n, b - n, a - n], axis=1)


def _separated_pairs(p: FloatArray, q: FloatArray) -> NDArray[np.bool_]:
    """Separating axis test of convex polygon pairs p[m], q[m] (m, corners, 2): True where apart.

    The candidate axes are the normals of every edge of both polygons; two convex polygons are apart
    exactly when their projections on one of them do not overlap.
    """
    edges = np.concatenate([np.roll(p, -1, axis=1) - p, np.roll(q, -1, axis=1) - q], axis=1)
    axes = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)  # (m, axes, 2)
    pa = np.einsum("mad,mcd->mac", axes, p)  # (m, axes, corners)
    qa = np.einsum("mad,mcd->mac", axes, q)
    apart = (pa.max(axis=2) < qa.min(axis=2)) | (qa.max(axis=2) < pa.min(axis=2))
    out: NDArray[np.bool_] = apart.any(axis=1)
    return out


@functools.lru_cache(maxsize=8)
def _pairs(n: int, apart: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Index pairs (i, j) of n items with j - i >= apart (np.triu_indices, kept: the rules ask 10 times a second)."""
    i, j = np.triu_indices(n, k=apart)
    i.setflags(write=False)
    j.setflags(write=False)
    return i, j


def self_collisions(points: FloatArray, height: float, wheel_radius: float) -> list[tuple[str, str]]:
    """Pairs of body parts that intersect: link rectangles two or more links apart, and wheel discs.

    Adjacent links meet at their joint, where the joint limits keep them apart, so only links i and j
    with |i - j| >= 2 are tested. Wheel pairs sit outside the links' sides, so a wheel can hit another
    wheel (discs of the wheel radius at two different joints) but not a link body. All pairs are tested
    at once (the rules run this at the status rate).
    """
    n_links = points.shape[0] - 1
    ends = np.asarray(points[: n_links + 1], dtype=float)
    i, j = _pairs(n_links, 2)
    hits: list[tuple[str, str]] = []
    if i.size:
        # only rectangles whose circumscribed circles overlap can meet: most pairs are far apart, and the
        # separating-axis test runs on the others (a conservative cut: the same pairs are found)
        centre = (ends[:-1] + ends[1:]) / 2.0
        seg = ends[1:] - ends[:-1]
        radius = np.hypot(np.hypot(seg[:, 0], seg[:, 1]) / 2.0, height / 2.0)
        gap = centre[i] - centre[j]
        near = np.hypot(gap[:, 0], gap[:, 1]) <= radius[i] + radius[j] + 1e-9
        i, j = i[near], j[near]
    if i.size:
        rects = _rectangles(ends, height / 2.0)
        touching = ~_separated_pairs(rects[i], rects[j])
        hits += [(f"link_{a}", f"link_{b}") for a, b in zip(i[touching], j[touching], strict=True)]
    wheels = np.asarray(points[:n_links], dtype=float)  # wheels 1..10 at P_0..P_9 and the tail pair at P_10
    names = [f"wheel_{k + 1}" for k in range(n_links - 1)] + ["tail_wheel"]
    wi, wj = _pairs(len(wheels), 1)
    gap = wheels[wi] - wheels[wj]
    close = np.hypot(gap[:, 0], gap[:, 1]) < 2.0 * wheel_radius
    hits += [(names[a], names[b]) for a, b in zip(wi[close], wj[close], strict=True)]
    return hits


def traversed(rear_x: float, finish_x: float) -> bool:
    """The robot has traversed the trackway once its rearmost support is past the last obstacle's front edge.

    A wheel on the ground bears on the point under its centre. Once the rearmost wheel's (the tail
    pair's) is beyond the last bump's front edge, the whole body rests on the flat ground that runs to
    the trackway's end (S2.1, Fig. 6): every obstacle of the trackway is behind it. No margin is chosen.
    """
    return rear_x > finish_x


def rear_support(points: FloatArray) -> float:
    """x of the rearmost wheel centre: wheels 1..10 at P_0..P_9 and the tail pair at joint 10 (P_10)."""
    n_links = points.shape[0] - 1
    return float(points[:n_links, 0].min())
