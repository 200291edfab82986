"""The end of a trial for a person: a one-screen summary and a side view of the robot over time (Fig. 4 style)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from snake_bringup.engine import TrialResult
from snake_core.config import SnakeConfig
from snake_core.terrain import Terrain

FloatArray = NDArray[np.float64]

SNAPSHOTS = 8  # robot outlines drawn in the still picture
GIF_FRAMES = 60


def _shapes(trial_dir: Path) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """Times and wheel centres (x, z per wheel) from the bag's /wheel_tracking, or None without tracking."""
    from snake_analysis.bag import BagError, read_bag

    try:
        data = read_bag(trial_dir / "bag")
    except BagError:
        return None
    if data.tracking is None or data.tracking.t.size == 0:
        return None
    return data.tracking.t, data.tracking.x, data.tracking.z


def write_pictures(trial_dir: Path, config: SnakeConfig, gif: bool = True) -> list[Path]:
    """trial.png (shapes at evenly spaced times over the terrain) and trial.gif; [] when the bag has no tracking."""
    shapes = _shapes(trial_dir)
    if shapes is None:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import cm
    from matplotlib.artist import Artist
    from matplotlib.patches import Circle

    result = TrialResult.read(trial_dir) if (trial_dir / "result.json").exists() else None
    case = result.case if result is not None else "i"
    terrain = Terrain(config.terrain, config.case(case))
    t, x, z = shapes
    radius = config.robot.wheels.radius
    x_lo = float(np.nanmin(x)) - 0.15
    x_hi = max(float(np.nanmax(x)) + 0.15, terrain.finish_x + 0.1)
    tx, tz = terrain.profile(0.002)
    keep = (tx >= x_lo) & (tx <= x_hi)

    def draw_terrain(ax: object) -> None:
        ax.fill_between(tx[keep], tz[keep], -0.05, color="#a0785a", alpha=0.8, lw=0)  # type: ignore[attr-defined]
        ax.axvline(terrain.finish_x, color="0.4", ls=":", lw=1)  # type: ignore[attr-defined]
        ax.set_xlim(x_hi, x_lo)  # type: ignore[attr-defined]  # head on the left (docs/conventions.md)
        ax.set_ylim(-0.02, max(0.25, float(np.nanmax(z)) + 0.08))  # type: ignore[attr-defined]
        ax.set_aspect("equal")  # type: ignore[attr-defined]
        ax.set_xlabel("x (m), forward is to the left")  # type: ignore[attr-defined]
        ax.set_ylabel("z (m)")  # type: ignore[attr-defined]

    title = f"{result.controller}, case {result.case}: {result.outcome} ({result.reason})" if result else trial_dir.name
    picks = np.unique(np.linspace(0, t.size - 1, SNAPSHOTS).round().astype(int))
    # one row per moment, like the paper's Fig. 4 sequence: overlaid outlines would hide each other
    fig, axes = plt.subplots(picks.size, 1, figsize=(9, 1.25 * picks.size + 0.6), dpi=100, sharex=True)
    colours = cm.viridis(np.linspace(0, 0.9, picks.size))
    for ax, colour, i in zip(np.atleast_1d(axes), colours, picks, strict=True):
        draw_terrain(ax)
        ax.plot(x[i], z[i], "-", color=colour, lw=2.5)
        for xc, zc in zip(x[i], z[i], strict=True):
            if math.isfinite(xc):
                ax.add_patch(Circle((xc, zc), radius, fill=False, color=colour, lw=0.8))
        ax.text(0.005, 0.78, f"t = {t[i] - t[0]:.0f} s", transform=ax.transAxes, fontsize=8)
        ax.set_ylabel("z (m)", fontsize=7)
        ax.tick_params(labelsize=7)
        if ax is not np.atleast_1d(axes)[-1]:
            ax.set_xlabel("")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    png = trial_dir / "trial.png"
    fig.savefig(png)
    plt.close(fig)
    written = [png]
    if gif:
        from matplotlib.animation import FuncAnimation, PillowWriter

        fig, ax = plt.subplots(figsize=(8, 3), dpi=80)
        draw_terrain(ax)
        (line,) = ax.plot([], [], "o-", color="#2a5caa", lw=2, ms=6)
        label = ax.text(0.01, 0.92, "", transform=ax.transAxes, fontsize=8)
        frames = np.unique(np.linspace(0, t.size - 1, GIF_FRAMES).round().astype(int))

        def frame(i: int) -> tuple[Artist, ...]:
            line.set_data(x[i], z[i])
            label.set_text(f"t = {t[i] - t[0]:5.1f} s")
            return line, label

        animation = FuncAnimation(fig, frame, frames=frames, blit=True)
        path = trial_dir / "trial.gif"
        animation.save(path, writer=PillowWriter(fps=10))
        plt.close(fig)
        written.append(path)
    return written


def print_summary(trial_dir: Path, result: TrialResult, pictures: list[Path]) -> None:
    """One screen: outcome, why, how long, how far, stalls, and where the files are."""
    bag = trial_dir / result.bag
    size = sum(p.stat().st_size for p in bag.glob("*")) if bag.is_dir() else 0
    lines = [
        "",
        f"  trial      {result.trial_id}   ({result.hardware}, seed {result.seed})",
        f"  controller {result.controller}    case {result.case}",
        f"  outcome    {result.outcome.upper()}: {result.reason}",
        f"  duration   {result.duration:.1f} s of trial time"
        + (f", {result.wall_time:.1f} s wall" if result.wall_time else ""),
        f"  distance   {result.distance * 100:.1f} cm forward (head wheel)",
        f"  stalls     {result.stalls}",
        f"  bag        {bag} ({size / 1e6:.1f} MB)",
    ]
    lines += [f"  picture    {p}" for p in pictures] or ["  picture    (none: the bag has no wheel tracking)"]
    lines.append(f"  result     {trial_dir / 'result.json'}")
    print("\n".join(lines))
