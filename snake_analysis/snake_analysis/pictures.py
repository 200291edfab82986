"""Side views of one trial (Fig. 4 style): the robot over the terrain at a few moments, reaction forces as arrows.

Seen from the robot's left side with the head on the left, as docs/conventions.md fixes the view:
x (forward) therefore increases to the left of the picture.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from snake_analysis import style
from snake_analysis.forces import ReactionForces
from snake_analysis.timeline import Frames
from snake_core.profile import Profile

FloatArray = NDArray[np.float64]

SNAPSHOTS = 5
ARROW_SCALE = 0.015  # m of arrow per N of reaction force: 5 N draws 7.5 cm, about three quarters of a link


class PictureError(Exception):
    """A trial without wheel tracking has no shape to draw."""


def snapshot_frames(frames: Frames, count: int = SNAPSHOTS) -> NDArray[np.intp]:
    """Evenly spaced frame indices where every wheel was tracked."""
    tracked = np.flatnonzero(np.isfinite(frames.wheel_x).all(axis=1) & np.isfinite(frames.wheel_z).all(axis=1))
    if tracked.size == 0:
        raise PictureError("no frame with every wheel tracked")
    picks = tracked[np.unique(np.linspace(0, tracked.size - 1, count).round().astype(int))]
    out: NDArray[np.intp] = picks.astype(np.intp)
    return out


def trial_picture(
    frames: Frames,
    forces: ReactionForces | None,
    profile: Profile | None,
    wheel_radius: float,
    title: str,
    stem: Path,
    count: int = SNAPSHOTS,
) -> Path:
    """One row per moment: terrain, body line, wheels, and F_r per wheel as an arrow coloured by |F_r|."""
    from matplotlib import cm, colormaps
    from matplotlib.colors import Normalize
    from matplotlib.patches import Circle

    picks = snapshot_frames(frames, count)
    x, z = frames.wheel_x, frames.wheel_z
    lo = float(np.nanmin(x[picks])) - 0.12
    hi = float(np.nanmax(x[picks])) + 0.12
    z_hi = float(np.nanmax(z[picks])) + 0.1
    mag = None
    if forces is not None:
        mag = np.hypot(forces.fx, forces.fz)
    top = float(np.nanmax(mag[picks])) if mag is not None and np.isfinite(mag[picks]).any() else 1.0
    norm = Normalize(0.0, max(top, 1e-6))
    cmap = colormaps[style.MAGNITUDE]
    fig, axes = style.figure(6.4, 1.0 * picks.size + 0.5, nrows=picks.size, ncols=1, sharex=True, squeeze=False)
    # placed by hand: constrained layout costs more than the drawing itself here
    fig.subplots_adjust(
        left=0.09, right=0.84, top=1 - 0.35 / fig.get_figheight(), bottom=0.45 / fig.get_figheight(), hspace=0.12
    )
    for ax, i in zip(axes[:, 0], picks, strict=True):
        if profile is not None:
            keep = (profile.x >= lo - 0.5) & (profile.x <= hi + 0.5)
            px, pz = profile.x[keep], profile.z[keep]
            ax.fill_between(px, pz, min(-0.03, float(pz.min()) - 0.03), color=style.TERRAIN, alpha=0.6, lw=0)
            ax.plot(px, pz, color=style.TERRAIN, lw=0.8)
        ax.plot(x[i], z[i], "-", color="0.2", lw=1.6, zorder=2)
        for xc, zc in zip(x[i], z[i], strict=True):
            ax.add_patch(Circle((xc, zc), wheel_radius, fill=False, color="0.2", lw=0.6, zorder=2))
        ax.plot(x[i, 0], z[i, 0], "o", ms=3, color=style.OKABE_ITO[5], zorder=4)  # head wheel
        if forces is not None and mag is not None:
            for w in range(x.shape[1]):
                f = mag[i, w]
                if not math.isfinite(f) or f <= 0:
                    continue
                ax.annotate(
                    "",
                    xy=(x[i, w] + ARROW_SCALE * forces.fx[i, w], z[i, w] + ARROW_SCALE * forces.fz[i, w]),
                    xytext=(x[i, w], z[i, w]),
                    arrowprops={
                        "arrowstyle": "-|>",
                        "color": cmap(norm(f)),
                        "lw": 1.2,
                        "mutation_scale": 7,
                        "shrinkA": 0,
                        "shrinkB": 0,
                    },
                    zorder=5,
                )
        ax.text(
            0.99,
            0.8,
            f"t = {frames.t[i] - frames.t[0]:.1f} s (trial clock)",
            transform=ax.transAxes,
            ha="right",
            fontsize=6,
        )
        ax.set_xlim(hi, lo)  # head on the left (docs/conventions.md): x grows to the left
        ax.set_ylim(-0.03, max(0.2, z_hi))
        ax.set_aspect("equal")
        ax.set_ylabel(r"$z$ (m)")
    axes[-1, 0].set_xlabel(r"$x$ (m), forward is to the left")
    if forces is not None:
        sm = cm.ScalarMappable(norm=norm, cmap=cmap)
        top_ax, low_ax = axes[0, 0], axes[-1, 0]
        top_ax.apply_aspect()
        low_ax.apply_aspect()
        hi_box, lo_box = top_ax.get_position(), low_ax.get_position()  # after the equal aspect shrank them
        cax = fig.add_axes((hi_box.x1 + 0.02, lo_box.y0, 0.018, hi_box.y1 - lo_box.y0))
        fig.colorbar(sm, cax=cax, label=r"$|F_r|$ (N), arrow: $F_r$ on the wheel")
    fig.suptitle(title, fontsize=8)
    return style.save(fig, stem)
