"""PNG figures in the paper's style: metric bars per controller and case (Fig. 7), 2-D histograms (Figs. 9-10), violins."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from snake_analysis.stats import Anova, Regression

FloatArray = NDArray[np.float64]

PAPER_CONTROLLERS = ("P", "P+HC", "P+HC-τ", "P+BC(A)", "P+BC(B)", "P+BC(C)", "P+HC+AP(A)", "P+HC+AP(B)")
PAPER_CASES = ("i", "ii", "iii", "iv", "v")
CASE_COLOURS = ("#4c72b0", "#55a868", "#c44e52", "#8172b2", "#ccb974")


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
    """mean[c][k] and sd[c][k] for controller c and case k (NaN where no trial)."""

    controllers: list[str]
    cases: list[str]
    mean: FloatArray
    sd: FloatArray


def bar_chart(data: BarData, title: str, ylabel: str, path: Path, scale: float = 1.0) -> Path:
    """Grouped bars: controllers along x, one bar per case, error bars of one s.d."""
    nc, nk = len(data.controllers), len(data.cases)
    if nc == 0 or nk == 0:
        raise FigureError(f"{title}: no trials to draw")
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * nc + 2), 3.6), dpi=110)
    width = 0.8 / nk
    x = np.arange(nc)
    for k, case in enumerate(data.cases):
        mean = data.mean[:, k] * scale
        sd = np.where(np.isfinite(data.sd[:, k]), data.sd[:, k] * scale, 0.0)
        ax.bar(
            x - 0.4 + width * (k + 0.5),
            np.nan_to_num(mean),
            width,
            yerr=sd,
            capsize=2,
            color=CASE_COLOURS[k % len(CASE_COLOURS)],
            label=f"case {case}",
            error_kw={"elinewidth": 0.8},
        )
    ax.set_xticks(x, [canonical(c) for c in data.controllers], rotation=30, ha="right", fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.spines[["top", "right"]].set_visible(False)
    ax.legend(fontsize=7, ncols=min(nk, 5), frameon=False, loc="upper left", bbox_to_anchor=(0, 1.18))
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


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
) -> Path:
    """Frame counts over (x, y) on a log colour scale, with the regression line and optional reference lines."""
    ok = np.isfinite(x) & np.isfinite(y)
    xs, ys = x[ok], y[ok]
    fig, ax = plt.subplots(figsize=(4.6, 3.6), dpi=110)
    if xs.size:
        if integer_x:
            lo, hi = math.floor(xs.min()), math.ceil(xs.max())
            xbins = np.arange(lo - 0.5, hi + 1.5, 1.0)
        else:
            xbins = np.linspace(xs.min(), xs.max() + 1e-9, 30)
        ybins = np.linspace(ys.min(), ys.max() + 1e-9, 30)
        from matplotlib.colors import LogNorm

        h = ax.hist2d(xs, ys, bins=[xbins, ybins], cmap="viridis", norm=LogNorm(), cmin=1)
        fig.colorbar(h[3], ax=ax, label="frames")
    else:
        ax.text(0.5, 0.5, "no frames qualify", ha="center", va="center", transform=ax.transAxes)
    if reg is not None and xs.size:
        gx = np.array([xs.min(), xs.max()])
        ax.plot(gx, reg.slope * gx + reg.intercept, "r-", lw=1.5, label=f"fit: r²={reg.r2:.2f}, P={reg.p:.2g}")
    for i, (label, rx, ry) in enumerate(reference or []):
        ax.plot(rx, ry, color="k", ls=("--", ":", "-.")[i % 3], lw=1, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    if reg is not None or reference:
        ax.legend(fontsize=7, frameon=False)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def violins(moving: FloatArray, stuck: FloatArray, result: Anova | None, title: str, path: Path) -> Path:
    """Slope distributions (deg) of moving and stuck frames side by side, with the ANOVA in the title."""
    groups = [np.degrees(g[np.isfinite(g)]) for g in (moving, stuck)]
    fig, ax = plt.subplots(figsize=(3.8, 3.6), dpi=110)
    present = [i for i, g in enumerate(groups) if g.size >= 2]
    if present:
        parts = ax.violinplot([groups[i] for i in present], positions=present, showmeans=True, showextrema=True)
        bodies = cast(list[Any], parts["bodies"])
        for body, i in zip(bodies, present, strict=True):
            body.set_facecolor(("#4c72b0", "#c44e52")[i])
            body.set_alpha(0.6)
    ax.set_xticks([0, 1], [f"moving (n={groups[0].size})", f"stuck (n={groups[1].size})"])
    ax.set_xlim(-0.6, 1.6)
    ax.set_ylabel("slope β (deg, negative downhill)")
    sub = f"F={result.f:.3g}, P={result.p:.2g}" if result is not None else "ANOVA: too few frames"
    ax.set_title(f"{title}\n{sub}", fontsize=9)
    ax.spines[["top", "right"]].set_visible(False)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
