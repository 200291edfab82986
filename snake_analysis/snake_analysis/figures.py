"""Figures in the paper's style: metric bars per controller and case (Fig. 7), 2-D histograms (Figs. 9-10), violins.

Every figure goes through snake_analysis.style (palette, fonts, PDF + SVG + 300 dpi PNG). Bars are
honest about what was run: a controller x case cell never run is marked "n/a", every bar says its n
and shows each trial as a point.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from snake_analysis import style
from snake_analysis.stats import Anova, Regression
from snake_analysis.trialstats import Fit, format_p, proportion

FloatArray = NDArray[np.float64]

PAPER_CONTROLLERS = ("P", "P+HC", "P+HC-τ", "P+BC(A)", "P+BC(B)", "P+BC(C)", "P+HC+AP(A)", "P+HC+AP(B)")
PAPER_CASES = ("i", "ii", "iii", "iv", "v")
CASE_COLOURS = style.CASE_COLOURS


class FigureError(Exception):
    """A figure was asked for with nothing to draw."""


def canonical(name: str) -> str:
    """Controller name as the paper spells it, so 'P+HC-tau' and 'P+BC-A' sort with 'P+HC-τ' and 'P+BC(A)'."""
    n = name.replace("tau", "τ").replace("TAU", "τ")
    for v in "ABC":
        for sep in ("-", "_", " "):
            if n.endswith(f"{sep}{v}"):
                n = f"{n[: -len(sep) - 1]}({v})"
    return n


def order_controllers(names: Sequence[str]) -> list[str]:
    """The paper's order first, anything else after it alphabetically."""
    rank = {c: i for i, c in enumerate(PAPER_CONTROLLERS)}
    return sorted(set(names), key=lambda c: (rank.get(canonical(c), len(rank)), c))


def order_cases(names: Sequence[str]) -> list[str]:
    rank = {c: i for i, c in enumerate(PAPER_CASES)}
    return sorted(set(names), key=lambda c: (rank.get(c, len(rank)), c))


@dataclass(frozen=True)
class BarData:
    """Per-trial values of one metric in each controller x case cell.

    ``values[(c, k)]`` are the trials' values in SI (finite ones only); ``ran`` the cells with any
    trial, so a cell that ran but has no value (energy with no successful trial) reads "n=0" while a
    cell never run reads "n/a". ``rate`` draws success rates (0/1 values) with a Wilson 95 % CI.
    """

    controllers: list[str]
    cases: list[str]
    values: dict[tuple[str, str], list[float]] = field(default_factory=dict)
    ran: frozenset[tuple[str, str]] = frozenset()
    rate: bool = False


def _cell(values: list[float], rate: bool) -> tuple[float, float, float]:
    """(height, low, high) of one bar; the whisker is ±1 s.d. (the paper's), or the Wilson CI for a rate."""
    v = np.asarray(values, dtype=float)
    if rate:
        p = proportion(int(np.sum(v > 0.5)), int(v.size))
        return p.rate, p.low, p.high
    m = float(v.mean())
    sd = float(v.std(ddof=1)) if v.size > 1 else math.nan
    return m, m - sd, m + sd


def bar_chart(data: BarData, title: str, ylabel: str, path: Path, scale: float = 1.0) -> Path:
    """Grouped bars: controllers along x, one bar per case; trials as points; n above each bar; n/a where not run."""
    from matplotlib.patches import Patch

    nc, nk = len(data.controllers), len(data.cases)
    if nc == 0 or nk == 0:
        raise FigureError(f"{title}: no trials to draw")
    fig, ax = style.figure(max(3.4, 0.75 * nc * max(1.0, nk / 2.5) + 1.6), 2.9)
    width = 0.8 / nk
    x = np.arange(nc)
    rng = np.random.default_rng(0)  # jitter of the trial points only; fixed so the figure is reproducible
    tops: list[float] = [0.0]
    missing: list[float] = []
    labels: list[tuple[float, float, str]] = []
    handles: list[Any] = []
    for k, case in enumerate(data.cases):
        colour = CASE_COLOURS[k % len(CASE_COLOURS)]
        for i, ctrl in enumerate(data.controllers):
            xc = x[i] - 0.4 + width * (k + 0.5)
            vals = data.values.get((ctrl, case), [])
            if (ctrl, case) not in data.ran:
                missing.append(xc)
                continue
            if not vals:
                labels.append((xc, 0.0, "n=0"))
                continue
            h, lo, hi = (v * scale for v in _cell(vals, data.rate))
            ax.bar(xc, h, width * 0.92, color=colour, alpha=0.55, edgecolor=colour, lw=0.6)
            if math.isfinite(lo) and math.isfinite(hi):
                ax.errorbar(xc, h, yerr=[[h - lo], [hi - h]], fmt="none", ecolor="k", elinewidth=0.7, capsize=1.5)
            pts = np.asarray(vals, dtype=float) * scale
            jitter = (rng.random(pts.size) - 0.5) * width * 0.5
            ax.plot(xc + jitter, pts, "o", ms=2.2, mfc="k", mec="white", mew=0.3, zorder=3)
            top = max(h, float(np.nanmax(pts)), hi if math.isfinite(hi) else h)
            tops.append(top)
            labels.append((xc, top, f"n={len(vals)}"))
        handles.append(Patch(facecolor=colour, alpha=0.55, edgecolor=colour, label=f"case {case}"))
    lows = [0.0, *(min(v) * scale for v in data.values.values() if v)]
    span = max(tops) - min(lows) or 1.0
    for xc, top, text in labels:
        ax.text(xc, top + 0.02 * span, text, ha="center", va="bottom", fontsize=5, rotation=90)
    for xc in missing:
        ax.bar(xc, 0.12 * span, width * 0.92, bottom=min(lows), fill=False, hatch="////", ec=style.MISSING, lw=0.4)
        ax.text(xc, min(lows) + 0.14 * span, "n/a", ha="center", va="bottom", fontsize=5, rotation=90, color="0.35")
    ax.set_ylim(min(lows) - 0.02 * span, max(tops) + 0.2 * span)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xticks(x, [canonical(c) for c in data.controllers], rotation=30, ha="right")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    whisker = "Wilson 95 % CI" if data.rate else "±1 s.d."
    ax.legend(
        handles=handles,
        frameon=False,
        loc="upper left",
        bbox_to_anchor=(1.0, 1.0),
        title=f"bar: {'rate' if data.rate else 'mean'}\nwhisker: {whisker}\npoint: one trial",
        title_fontsize=6,
    )
    return style.save(fig, path)


def _fit_label(f: Fit) -> str:
    level = f"{f.n} frames" if f.method.startswith("frame") else f"{f.groups} trials"
    short = {"frame": "frame-pooled OLS", "mixed": "mixed model", "OLS, c": "cluster-robust OLS"}
    name = next((v for k, v in short.items() if f.method.startswith(k)), f.method)
    return f"{name}: slope {f.slope:.3g}, {format_p(f.p)} ({level})"


def hist2d(
    x: FloatArray,
    y: FloatArray,
    reg: Regression | None,
    xlabel: str,
    ylabel: str,
    title: str,
    path: Path,
    reference: list[tuple[str, FloatArray, FloatArray]] | None = None,
    integer_x: bool = False,
    fits: Sequence[Fit] = (),
) -> Path:
    """Frame counts over (x, y) on a log colour scale, with the fitted lines and optional reference lines."""
    from matplotlib.colors import LogNorm

    ok = np.isfinite(x) & np.isfinite(y)
    xs, ys = x[ok], y[ok]
    fig, ax = style.figure(4.2, 3.2)
    if xs.size:
        if integer_x:
            lo, hi = math.floor(xs.min()), math.ceil(xs.max())
            xbins = np.arange(lo - 0.5, hi + 1.5, 1.0)
        else:
            xbins = np.linspace(xs.min(), xs.max() + 1e-9, 30)
        ybins = np.linspace(ys.min(), ys.max() + 1e-9, 30)
        h = ax.hist2d(xs, ys, bins=[xbins, ybins], cmap=style.SEQUENTIAL, norm=LogNorm(), cmin=1)
        fig.colorbar(h[3], ax=ax, label="frames")
    else:
        ax.text(0.5, 0.5, "no frames qualify", ha="center", va="center", transform=ax.transAxes)
    drawn = list(fits)
    if not drawn and reg is not None:
        drawn = [Fit("frame-pooled OLS", reg.slope, reg.intercept, reg.stderr, reg.p, reg.dof, reg.n, 0)]
    cluster = next((f for f in fits if f.method.startswith("OLS, c")), None)
    if xs.size:
        gx = np.array([xs.min(), xs.max()])
        lines = [f for f in drawn if not f.method.startswith("OLS, c")][:2]
        for f, ls in zip(lines, ("-", "--"), strict=False):
            label = _fit_label(f)
            if cluster is not None and f.method.startswith("frame"):
                # the same OLS line; its P with errors clustered by trial
                label += f"\n  same line, cluster-robust by trial: {format_p(cluster.p)} ({cluster.groups} trials)"
            ax.plot(gx, f.slope * gx + f.intercept, color=style.FIT, ls=ls, lw=1.3, label=label)
    for i, (label, rx, ry) in enumerate(reference or []):
        ax.plot(rx, ry, color="k", ls=(":", "-.", (0, (5, 2, 1, 2, 1, 2)))[i % 3], lw=0.9, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    if drawn or reference:
        ax.legend(frameon=False, loc="upper left", bbox_to_anchor=(0.0, -0.18), ncols=1)
    return style.save(fig, path)


def violins(
    moving: FloatArray,
    stuck: FloatArray,
    result: Anova | None,
    title: str,
    path: Path,
    trial_means: tuple[FloatArray, FloatArray] | None = None,
    fits: Sequence[Fit] = (),
) -> Path:
    """Slope distributions (deg) of moving and stuck frames side by side; each trial's mean as a point."""
    groups = [np.degrees(g[np.isfinite(g)]) for g in (moving, stuck)]
    fig, ax = style.figure(3.2, 3.0)
    present = [i for i, g in enumerate(groups) if g.size >= 2]
    if present:
        parts = ax.violinplot([groups[i] for i in present], positions=present, showmeans=True, showextrema=True)
        bodies = cast(list[Any], parts["bodies"])
        for body, i in zip(bodies, present, strict=True):
            body.set_facecolor((style.MOVING, style.STUCK)[i])
            body.set_alpha(0.5)
        for key in ("cbars", "cmins", "cmaxes", "cmeans"):
            if key in parts:
                parts[key].set_color("0.25")
                parts[key].set_linewidth(0.8)
    if trial_means is not None:
        for i, m in enumerate(trial_means):
            pts = np.degrees(m[np.isfinite(m)])
            ax.plot(
                np.full(pts.size, i) + np.linspace(-0.08, 0.08, pts.size),
                pts,
                "o",
                ms=2.5,
                mfc="k",
                mec="white",
                mew=0.3,
                label="one trial's mean" if i == 0 else None,
            )
        ax.legend(frameon=False, loc="upper right", fontsize=6)
    ax.set_xticks([0, 1], [f"moving\n(n={groups[0].size} frames)", f"stuck\n(n={groups[1].size} frames)"])
    ax.set_xlim(-0.6, 1.6)
    ax.set_ylabel(r"slope $\beta$ (°, negative downhill)")
    ax.ticklabel_format(axis="y", useOffset=False)  # an offset label reads as data when all slopes are alike
    lines = [
        f"frame-pooled ANOVA: F={result.f:.3g}, {format_p(result.p)}" if result is not None else "ANOVA: too few frames"
    ]
    for f in fits:
        if f.method.startswith("OLS, c"):
            lines.append(f"cluster-robust by trial ({f.groups} trials): {format_p(f.p)}")
        elif f.method.startswith("mixed"):
            lines.append(f"mixed model ({f.groups} trials): {format_p(f.p)}")
    ax.set_title(title + "\n" + "\n".join(lines), fontsize=7)
    return style.save(fig, path)
