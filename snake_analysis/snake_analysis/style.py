"""The one figure style: colour-blind-safe palette, math labels, and PDF + SVG + 300 dpi PNG output."""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

# Okabe & Ito (2008), "Color Universal Design": distinguishable with every common colour-vision deficiency.
OKABE_ITO = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00", "#F0E442", "#000000")
CASE_COLOURS = OKABE_ITO[:5]  # cases i..v
MOVING, STUCK = OKABE_ITO[0], OKABE_ITO[5]
FIT = OKABE_ITO[5]  # fitted lines
SEQUENTIAL = "cividis"  # perceptually uniform and colour-blind safe: 2-D histograms
MAGNITUDE = "plasma"  # force magnitudes on trial pictures
MISSING = "0.55"  # grey of "n/a" marks
TERRAIN = "#8c6d4f"

DPI = 300
FORMATS = ("pdf", "svg", "png")
_formats: list[tuple[str, ...]] = [FORMATS]


def set_formats(formats: tuple[str, ...]) -> None:
    """Which files save() writes besides the PNG (always written: the report embeds it)."""
    unknown = [f for f in formats if f not in FORMATS]
    if unknown:
        raise ValueError(f"unknown figure format(s) {', '.join(unknown)}; choose from {', '.join(FORMATS)}")
    _formats[0] = tuple(dict.fromkeys([*formats, "png"]))


RC: dict[str, Any] = {
    "font.size": 8,
    "axes.titlesize": 9,
    "axes.labelsize": 8,
    "legend.fontsize": 7,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "mathtext.fontset": "dejavusans",
    "svg.fonttype": "none",  # text stays text in the SVG
    "pdf.fonttype": 3,  # matplotlib's own subsetting: 5x faster to write than TrueType (42) embedding
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.03,
    "figure.dpi": 100,
}


def figure(width: float, height: float, **kwargs: Any) -> tuple[Any, Any]:
    """A figure and axes under the house style (width and height in inches).

    The style is set process-wide because matplotlib reads most parameters when an artist is made,
    not when the figure is saved; every figure of the analysis goes through here.
    """
    matplotlib.rcParams.update(cast(Any, RC))
    return plt.subplots(figsize=(width, height), **kwargs)


def save(fig: Any, stem: Path) -> Path:
    """Write ``stem``.pdf, .svg and .png (300 dpi; see set_formats), close the figure, and return the PNG's path."""
    stem = Path(stem)
    if stem.suffix in (".png", ".pdf", ".svg"):
        stem = stem.with_suffix("")
    for ext in _formats[0]:
        fig.savefig(stem.with_suffix(f".{ext}"), dpi=DPI)
    plt.close(fig)
    return stem.with_suffix(".png")


def outputs(png: Path) -> list[Path]:
    """The three files save() wrote for ``png``."""
    return [Path(png).with_suffix(f".{ext}") for ext in FORMATS]
