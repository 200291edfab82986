"""A sweep's analysis: success rate (Wilson 95 % CI) and the paper's metrics (t 95 % CI) as functions of each swept value."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from scipy import stats as sps

from snake_analysis.figures import canonical
from snake_analysis.metrics import Constants
from snake_analysis.trial import TrialError, default_constants, load_trial

# The paper's per-trial metrics (S3.1, S4) with the unit and scale they are plotted in.
METRICS: dict[str, tuple[str, float]] = {
    "clearance": ("mm", 1e3),
    "max_torque": ("N*m", 1.0),
    "max_total_current": ("A", 1.0),
    "propulsion": ("N", 1.0),
    "energy": ("J", 1.0),
}
MAX_BINS = 5


class SweepAnalysisError(Exception):
    """The folder is not a sweep, or holds no finished trial."""


@dataclass
class SweepReport:
    """What analyze_sweep wrote."""

    markdown: Path
    csv: Path
    summary: Path
    figures: list[Path] = field(default_factory=list)
    trials: int = 0
    skipped: list[tuple[str, str]] = field(default_factory=list)


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (better than the normal one at small n or near 0 and 1)."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def mean_ci(values: Sequence[float], level: float = 0.95) -> tuple[float, float, float]:
    """Mean and Student-t confidence interval of the finite values (NaN where fewer than one / two)."""
    x = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    m = float(x.mean())
    if x.size < 2:
        return m, math.nan, math.nan
    half = float(sps.t.ppf(0.5 + level / 2, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
    return m, m - half, m + half


def _number(value: Any) -> float:
    """A swept value as a number in the unit it was given in ('2.5 mm' -> 2.5)."""
    if isinstance(value, (int, float)):
        return float(value)
    return float(str(value).split()[0])


def _rows(
    folder: Path, doc: dict[str, Any], constants: Constants
) -> tuple[list[dict[str, Any]], list[tuple[str, str]]]:
    rows: list[dict[str, Any]] = []
    skipped: list[tuple[str, str]] = []
    keys = [v["key"] for v in doc["varies"]]
    for point in doc["points"]:
        for result_path in sorted((folder / point["id"]).glob("*/result.json")):
            trial_dir = result_path.parent
            try:
                result = json.loads(result_path.read_text())
            except (OSError, ValueError) as exc:
                skipped.append((str(trial_dir), f"result.json unreadable ({exc})"))
                continue
            if result.get("outcome") not in ("success", "failure"):
                skipped.append((str(trial_dir), f"outcome {result.get('outcome')!r}"))
                continue
            row: dict[str, Any] = {
                "point": point["id"],
                **{k: _number(point["overrides"][k]) for k in keys},
                "controller": result.get("controller", "?"),
                "case": result.get("case", "?"),
                "seed": result.get("seed", -1),
                "success": 1.0 if result["outcome"] == "success" else 0.0,
            }
            try:
                metrics = load_trial(trial_dir, constants).metrics
                row.update({m: float(getattr(metrics, m)) for m in METRICS})
            except TrialError as exc:
                row.update(dict.fromkeys(METRICS, math.nan))
                skipped.append((str(trial_dir), f"metrics unavailable ({exc})"))
            rows.append(row)
    return rows, skipped


def _bins(values: np.ndarray, grid: bool) -> tuple[np.ndarray, np.ndarray]:
    """Group index per value and each group's x: the grid's own values, or up to 5 quantile bins of a sample."""
    distinct = np.unique(values)
    if grid or distinct.size <= MAX_BINS:
        return np.searchsorted(distinct, values), distinct
    edges = np.quantile(values, np.linspace(0, 1, MAX_BINS + 1))
    index = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, MAX_BINS - 1)
    centres = np.array([values[index == b].mean() if (index == b).any() else np.nan for b in range(MAX_BINS)])
    return index, centres


def summarize(rows: list[dict[str, Any]], key: str, grid: bool) -> list[dict[str, Any]]:
    """Per controller and value (bin) of ``key``: trials, success rate and CI, each metric's mean and CI."""
    out: list[dict[str, Any]] = []
    for controller in sorted({r["controller"] for r in rows}):
        mine = [r for r in rows if r["controller"] == controller]
        index, xs = _bins(np.array([r[key] for r in mine], dtype=float), grid)
        for b, x in enumerate(xs):
            group = [r for r, i in zip(mine, index, strict=True) if i == b]
            if not group:
                continue
            wins = int(sum(r["success"] for r in group))
            lo, hi = wilson(wins, len(group))
            entry: dict[str, Any] = {
                "key": key,
                "value": float(x),
                "controller": controller,
                "trials": len(group),
                "success": wins / len(group),
                "success_lo": lo,
                "success_hi": hi,
            }
            for m in METRICS:
                mean, mlo, mhi = mean_ci([r[m] for r in group])
                entry.update({m: mean, f"{m}_lo": mlo, f"{m}_hi": mhi})
            out.append(entry)
    return out


def _plot(summary: list[dict[str, Any]], key: str, unit: str, metric: str, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(5.2, 3.4), dpi=110)
    scale = 1.0 if metric == "success" else METRICS[metric][1]
    for controller in sorted({s["controller"] for s in summary}):
        pts = [s for s in summary if s["controller"] == controller]
        x = np.array([p["value"] for p in pts])
        y = np.array([p[metric] for p in pts]) * scale
        lo = np.array([p[f"{metric}_lo"] for p in pts]) * scale
        hi = np.array([p[f"{metric}_hi"] for p in pts]) * scale
        err = np.vstack([np.nan_to_num(y - lo), np.nan_to_num(hi - y)])
        ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=canonical(controller))
    label = "success rate" if metric == "success" else f"{metric.replace('_', ' ')} ({METRICS[metric][0]})"
    ax.set_xlabel(f"{key}" + (f" ({unit})" if unit else ""))
    ax.set_ylabel(label)
    if metric == "success":
        ax.set_ylim(-0.05, 1.05)
    ax.set_title(f"{label} vs {key.rsplit('.', 1)[-1]} (95 % CI)", fontsize=9)
    ax.spines[["top", "right"]].set_visible(False)
    ax.legend(fontsize=7, frameon=False)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _fmt(x: float, scale: float = 1.0) -> str:
    return "-" if not math.isfinite(x) else f"{x * scale:.3g}"


def analyze_sweep(folder: Path, out: Path, constants: Constants | None = None) -> SweepReport:
    """Read <folder>/sweep.json and every finished trial; write sweep.csv, summary.csv, figures and sweep.md."""
    manifest = folder / "sweep.json"
    try:
        doc = json.loads(manifest.read_text())
        varies = [(str(v["key"]), str(v.get("unit", ""))) for v in doc["varies"]]
        if not isinstance(doc["points"], list):
            raise TypeError("points is not a list")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise SweepAnalysisError(f"{manifest}: not a sweep manifest ({exc})") from exc
    rows, skipped = _rows(folder, doc, constants or default_constants())
    if not rows:
        raise SweepAnalysisError(f"{folder}: no finished trial to analyse")
    out.mkdir(parents=True, exist_ok=True)
    grid = "grid" in doc
    columns = list(rows[0])
    table = out / "sweep.csv"
    with table.open("w", newline="") as f:
        writer = csv.DictWriter(f, columns)
        writer.writeheader()
        writer.writerows(rows)
    summaries = {key: summarize(rows, key, grid) for key, _ in varies}
    summary_path = out / "summary.csv"
    flat = [s for key, _ in varies for s in summaries[key]]
    with summary_path.open("w", newline="") as f:
        writer = csv.DictWriter(f, list(flat[0]))
        writer.writeheader()
        writer.writerows(flat)
    report = SweepReport(markdown=out / "sweep.md", csv=table, summary=summary_path, trials=len(rows), skipped=skipped)
    lines = [
        f"# Sweep of {', '.join(k for k, _ in varies)}",
        "",
        f"{len(rows)} trials of {len(doc['points'])} points ({'grid' if grid else 'random sample'}), "
        f"controllers {', '.join(doc['controllers'])}, cases {', '.join(doc['cases'])}, "
        f"{doc['trials']} seeds each. Success: Wilson 95 % interval; metrics: mean and Student-t 95 % interval.",
        "",
    ]
    for n, (key, unit) in enumerate(varies):
        figs = [_plot(summaries[key], key, unit, "success", out / f"sweep_{n}_success.png")]
        figs += [_plot(summaries[key], key, unit, m, out / f"sweep_{n}_{m}.png") for m in METRICS]
        report.figures += figs
        lines += [f"## {key}" + (f" ({unit})" if unit else ""), ""]
        head = ["controller", "value", "trials", "success (95 % CI)"] + [f"{m} ({METRICS[m][0]})" for m in METRICS]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for s in summaries[key]:
            cells = [
                canonical(s["controller"]),
                _fmt(s["value"]),
                str(s["trials"]),
                f"{s['success']:.2f} ({_fmt(s['success_lo'])}-{_fmt(s['success_hi'])})",
            ] + [
                f"{_fmt(s[m], METRICS[m][1])} ({_fmt(s[f'{m}_lo'], METRICS[m][1])}-{_fmt(s[f'{m}_hi'], METRICS[m][1])})"
                for m in METRICS
            ]
            lines.append("| " + " | ".join(cells) + " |")
        lines += [""] + [f"![{f.stem}]({f.name})" for f in figs] + [""]
    if skipped:
        lines += ["## Not analysed", ""] + [f"- {p}: {why}" for p, why in skipped] + [""]
    report.markdown.write_text("\n".join(lines))
    return report
