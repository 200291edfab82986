"""Physical end rules of S2.3 on the body's shape: flipping over, self-collision, traversal (ROS-free).

The robot is the chain of docs/conventions.md in the x-z plane: links 0..10 as rectangles of the
robot's length x body height, wheels as discs of the wheel radius at the joints (wheel k at the
anterior end of link k-1, the tail pair at joint 10). ``snake_bringup.rules`` calls these each tick.
"""

from __future__ import annotations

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


def _rectangle(a: FloatArray, b: FloatArray, half_height: float) -> FloatArray:
    """Corners of the rectangle with centre line a-b and the given half height."""
    d = b - a
    n = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-12) * half_height
    return np.array([a + n, b + n, b - n, a - n])


def _separated(p: FloatArray, q: FloatArray) -> bool:
    """Separating axis test of two convex polygons (corners in order)."""
    for poly in (p, q):
        edges = np.roll(poly, -1, axis=0) - poly
        for e in edges:
            axis = np.array([-e[1], e[0]])
            a, b = p @ axis, q @ axis
            if a.max() < b.min() or b.max() < a.min():
                return True
    return False


def _segment_distance(p: FloatArray, a: FloatArray, b: FloatArray) -> float:
    d = b - a
    t = float(np.clip(np.dot(p - a, d) / max(float(np.dot(d, d)), 1e-24), 0.0, 1.0))
    return float(np.hypot(*(p - (a + t * d))))


def self_collisions(points: FloatArray, height: float, wheel_radius: float) -> list[tuple[str, str]]:
    """Pairs of body parts that intersect: link rectangles two or more links apart, and wheel discs.

    Adjacent links meet at their joint, where the joint limits keep them apart, so only links i and j
    with |i - j| >= 2 are tested. Wheel pairs sit outside the links' sides, so a wheel can hit another
    wheel (discs of the wheel radius at two different joints) but not a link body.
    """
    n_links = points.shape[0] - 1
    rects = [_rectangle(points[k], points[k + 1], height / 2.0) for k in range(n_links)]
    hits: list[tuple[str, str]] = []
    for i in range(n_links):
        for j in range(i + 2, n_links):
            if not _separated(rects[i], rects[j]):
                hits.append((f"link_{i}", f"link_{j}"))
    wheels = points[:n_links]  # wheels 1..10 at P_0..P_9 and the tail pair at P_10
    names = [f"wheel_{k + 1}" for k in range(n_links - 1)] + ["tail_wheel"]
    for i in range(len(wheels)):
        for j in range(i + 1, len(wheels)):
            if float(np.hypot(*(wheels[i] - wheels[j]))) < 2.0 * wheel_radius:
                hits.append((names[i], names[j]))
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
