"""A folder of trials: metrics per trial, mean ± s.d. per controller and case, S3.3 tests, CSV, figures, report."""

from __future__ import annotations

import csv
import html
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from snake_analysis import figures as fg
from snake_analysis.metrics import Constants
from snake_analysis.stats import Anova, FrameStats, Regression, StatsSummary, ideal_torque, summarize
from snake_analysis.trial import TrialError, TrialMetrics, default_constants, load_trial


class ReportError(Exception):
    """The input path holds no trial that could be analysed, or the output cannot be written."""


# (TrialMetrics field, title, unit shown, scale from SI to the unit shown); energy uses successful trials (S4.2)
METRICS: tuple[tuple[str, str, str, float], ...] = (
    ("success", "Success rate", "%", 100.0),
    ("clearance", "Clearance", "mm", 1000.0),
    ("max_torque", "Maximal torque", "N·m", 1.0),
    ("max_total_current", "Maximal total current", "A", 1.0),
    ("propulsion", "Average total propulsion", "N", 1.0),
    ("energy", "Electrical energy (successful trials)", "J", 1.0),
)


@dataclass(frozen=True)
class GroupSummary:
    """Mean and sample s.d. of each metric over the trials of one controller in one case (SI units)."""

    controller: str
    case: str
    trials: int
    successes: int
    mean: dict[str, float]
    sd: dict[str, float]


@dataclass
class Report:
    """What analyze_folder wrote and computed."""

    out: Path
    trials: list[TrialMetrics]
    skipped: list[tuple[str, str]]  # (path, reason)
    groups: list[GroupSummary]
    stats: StatsSummary
    figures: dict[str, Path] = field(default_factory=dict)
    csv: dict[str, Path] = field(default_factory=dict)
    markdown: Path | None = None
    html: Path | None = None


def discover(path: Path) -> tuple[list[Path], list[tuple[str, str]]]:
    """Trial directories under ``path`` (or ``path`` itself), and bags skipped for lack of a result.json."""
    path = Path(path)
    if (path / "result.json").is_file() or (path / "metadata.yaml").is_file():
        return [path], []
    if not path.is_dir():
        raise ReportError(f"{path}: no such directory")
    trials = sorted({p.parent for p in path.rglob("result.json")})
    skipped: list[tuple[str, str]] = []
    for meta in sorted(path.rglob("metadata.yaml")):
        bag = meta.parent
        if any(bag.is_relative_to(t) for t in trials):
            continue
        skipped.append((str(bag), f"{bag.parent / 'result.json'} missing: a bag without its trial's outcome"))
    return trials, skipped


def _mean_sd(values: Iterable[float]) -> tuple[float, float]:
    v = np.array([x for x in values if math.isfinite(x)], dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else math.nan


def group(trials: list[TrialMetrics]) -> list[GroupSummary]:
    """S3.1: mean and s.d. across the trials of each controller in each case."""
    keys = {(t.controller, t.case) for t in trials}
    ctrl = fg.order_controllers([k[0] for k in keys])
    cases = fg.order_cases([k[1] for k in keys])
    out = []
    for c in ctrl:
        for k in cases:
            members = [t for t in trials if t.controller == c and t.case == k]
            if not members:
                continue
            mean: dict[str, float] = {}
            sd: dict[str, float] = {}
            for name, *_ in METRICS:
                pool = [t for t in members if t.success == 1.0] if name == "energy" else members
                mean[name], sd[name] = _mean_sd(float(getattr(t, name)) for t in pool)
            mean["stalls"], sd["stalls"] = _mean_sd(float(t.stalls) for t in members)
            out.append(GroupSummary(c, k, len(members), sum(t.success == 1.0 for t in members), mean, sd))
    return out


def _bar_data(groups: list[GroupSummary], metric: str) -> fg.BarData:
    ctrl = fg.order_controllers([g.controller for g in groups])
    cases = fg.order_cases([g.case for g in groups])
    mean = np.full((len(ctrl), len(cases)), np.nan)
    sd = np.full_like(mean, np.nan)
    for g in groups:
        i, k = ctrl.index(g.controller), cases.index(g.case)
        mean[i, k], sd[i, k] = g.mean[metric], g.sd[metric]
    return fg.BarData(ctrl, cases, mean, sd)


def write_csv(path: Path, header: list[str], rows: Iterable[Sequence[object]]) -> Path:
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path


def _stats_rows(s: StatsSummary) -> list[list[str | float]]:
    rows: list[list[str | float]] = []
    regs: list[tuple[str, Regression | None]] = [
        ("suspended_links_no_contact_vs_end_force", s.suspended_force),
        ("suspended_links_negative_torque_vs_end_force", s.suspended_torque),
        ("max_torque_vs_nearest_wheel_force", s.torque_force),
    ]
    for name, r in regs:
        if r is None:
            rows.append([name, "regression", *[math.nan] * 7])
        else:
            rows.append([name, "regression", r.slope, r.intercept, r.r2, r.p, r.dof, r.n, math.nan])
    avs: list[tuple[str, Anova | None]] = [
        ("slope_under_largest_vertical_force_moving_vs_stuck", s.slope_max_force),
        ("steepest_slope_in_contact_moving_vs_stuck", s.slope_steepest),
    ]
    for name, a in avs:
        if a is None:
            rows.append([name, "anova", *[math.nan] * 7])
        else:
            rows.append([name, "anova", math.nan, math.nan, math.nan, a.p, a.dof_within, sum(a.counts), a.f])
    return rows


STATS_HEADER = ["test", "kind", "slope", "intercept", "r2", "p", "dof", "n", "F"]


def _figures(
    out: Path, groups: list[GroupSummary], pooled: FrameStats, s: StatsSummary, k: Constants
) -> dict[str, Path]:
    figs: dict[str, Path] = {}
    for name, title, unit, scale in METRICS:
        figs[name] = fg.bar_chart(_bar_data(groups, name), title, f"{title} ({unit})", out / f"bar_{name}.png", scale)
    figs["suspended_no_contact"] = fg.hist2d(
        pooled.suspended_links_force,
        pooled.end_force_force,
        s.suspended_force,
        "links in the longest suspended section",
        "F_r,z at its two ends (N)",
        "Suspended section, criterion 1 (no inner contact force)",
        out / "hist_suspended_no_contact.png",
        integer_x=True,
    )
    figs["suspended_negative_torque"] = fg.hist2d(
        pooled.suspended_links_torque,
        pooled.end_force_torque,
        s.suspended_torque,
        "links in the longest suspended section",
        "F_r,z at its two ends (N)",
        "Suspended section, criterion 2 (inner torques negative)",
        out / "hist_suspended_negative_torque.png",
        integer_x=True,
    )
    fz = pooled.nearest_force[np.isfinite(pooled.nearest_force)]
    gx = np.linspace(0.0, float(fz.max()) if fz.size and fz.max() > 0 else 10.0, 20)
    weight = k.link_mass * 9.81
    reference = [(f"ideal, n_f=n_b={n}", gx, ideal_torque(gx, n, n, k.link_length, weight)) for n in (1, 2, 4)]
    figs["torque_force"] = fg.hist2d(
        pooled.nearest_force,
        pooled.max_torque,
        s.torque_force,
        "F_r,z on the wheel at the joint (N)",
        "maximum joint torque τ (N·m)",
        "Maximum joint torque vs nearest-wheel vertical force",
        out / "hist_torque_force.png",
        reference=reference,
    )
    figs["slope_max_force"] = fg.violins(
        pooled.slope_max_force[pooled.moving],
        pooled.slope_max_force[~pooled.moving],
        s.slope_max_force,
        "Slope under the largest vertical force",
        out / "violin_slope_max_force.png",
    )
    figs["slope_steepest"] = fg.violins(
        pooled.slope_steepest[pooled.moving],
        pooled.slope_steepest[~pooled.moving],
        s.slope_steepest,
        "Steepest downhill in contact",
        out / "violin_slope_steepest.png",
    )
    return figs


def _fmt(x: float, digits: int = 3) -> str:
    return "—" if not math.isfinite(x) else f"{x:.{digits}g}"


def _pm(g: GroupSummary, name: str, scale: float) -> str:
    m, s = g.mean[name] * scale, g.sd[name] * scale
    return _fmt(m) if not math.isfinite(s) else f"{_fmt(m)} ± {_fmt(s, 2)}"


def _tables(report: Report) -> list[tuple[str, list[str], list[list[str]]]]:
    summary_head = ["controller", "case", "trials", *[f"{t} ({u})" for _, t, u, _ in METRICS], "stalls"]
    summary_rows = [
        [
            fg.canonical(g.controller),
            g.case,
            str(g.trials),
            *[_pm(g, n, sc) for n, _, _, sc in METRICS],
            _pm(g, "stalls", 1),
        ]
        for g in report.groups
    ]
    stat_rows = [[c if isinstance(c, str) else _fmt(float(c), 4) for c in r] for r in _stats_rows(report.stats)]
    trial_head = [
        "trial",
        "controller",
        "case",
        "outcome",
        "clearance (mm)",
        "τmax (N·m)",
        "Imax (A)",
        "prop. (N)",
        "E (J)",
        "stalls",
        "notes",
    ]
    trial_rows = [
        [
            t.trial_id,
            fg.canonical(t.controller),
            t.case,
            t.outcome or "?",
            _fmt(t.clearance * 1000),
            _fmt(t.max_torque),
            _fmt(t.max_total_current),
            _fmt(t.propulsion),
            _fmt(t.energy),
            str(t.stalls),
            t.notes,
        ]
        for t in report.trials
    ]
    return [
        ("Mean ± s.d. per controller and case (S3.1, S4.1, S4.2)", summary_head, summary_rows),
        ("Statistics of S3.3 (pooled frames)", STATS_HEADER, stat_rows),
        ("Trials", trial_head, trial_rows),
    ]


FIGURE_TITLES = {
    "success": "Success rate (S3.1.1)",
    "clearance": "Clearance (S3.1.2)",
    "max_torque": "Maximal torque (S3.1.3)",
    "max_total_current": "Maximal total current (S3.1.4)",
    "propulsion": "Average total propulsion (S4.1)",
    "energy": "Electrical energy, successful trials (S4.2)",
    "suspended_no_contact": "Longest suspended section vs end forces, criterion 1 (S3.3)",
    "suspended_negative_torque": "Longest suspended section vs end forces, criterion 2 (S3.3)",
    "torque_force": "Maximum joint torque vs nearest-wheel vertical force, with the ideal relation (S3.3)",
    "slope_max_force": "Slope under the largest vertical force, moving vs stuck (S3.3)",
    "slope_steepest": "Steepest downhill in contact, moving vs stuck (S3.3)",
}


def _markdown(report: Report) -> str:
    lines = ["# Trial analysis", "", f"{len(report.trials)} trials analysed, {len(report.skipped)} skipped.", ""]
    if report.skipped:
        lines += ["## Skipped", ""] + [f"- `{p}`: {why}" for p, why in report.skipped] + [""]
    tables = _tables(report)
    title, head, rows = tables[0]
    lines += [f"## {title}", "", _md_table(head, rows), ""]
    lines += ["## Figures", ""]
    for key, path in report.figures.items():
        lines += [f"### {FIGURE_TITLES.get(key, key)}", "", f"![{key}]({path.name})", ""]
    for title, head, rows in tables[1:]:
        lines += [f"## {title}", "", _md_table(head, rows), ""]
    if report.stats.notes:
        lines += ["Notes: " + "; ".join(report.stats.notes), ""]
    return "\n".join(lines)


def _md_table(head: list[str], rows: list[list[str]]) -> str:
    def cell(s: str) -> str:
        return s.replace("|", "\\|")

    out = ["| " + " | ".join(cell(h) for h in head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(cell(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def _html(report: Report) -> str:
    e: Callable[[str], str] = html.escape
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>Trial analysis</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse;font-size:12px}"
        "td,th{border:1px solid #ccc;padding:2px 6px}img{max-width:100%}</style></head><body>",
        f"<h1>Trial analysis</h1><p>{len(report.trials)} trials analysed, {len(report.skipped)} skipped.</p>",
    ]
    if report.skipped:
        parts.append(
            "<h2>Skipped</h2><ul>"
            + "".join(f"<li><code>{e(p)}</code>: {e(w)}</li>" for p, w in report.skipped)
            + "</ul>"
        )
    tables = _tables(report)

    def table(title: str, head: list[str], rows: list[list[str]]) -> str:
        th = "".join(f"<th>{e(h)}</th>" for h in head)
        trs = "".join("<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in rows)
        return f"<h2>{e(title)}</h2><table><tr>{th}</tr>{trs}</table>"

    parts.append(table(*tables[0]))
    parts.append("<h2>Figures</h2>")
    for key, path in report.figures.items():
        parts.append(f"<h3>{e(FIGURE_TITLES.get(key, key))}</h3><img src='{e(path.name)}' alt='{e(key)}'>")
    parts += [table(*t) for t in tables[1:]]
    if report.stats.notes:
        parts.append("<p>Notes: " + e("; ".join(report.stats.notes)) + "</p>")
    parts.append("</body></html>")
    return "\n".join(parts)


def analyze_folder(
    path: Path,
    out: Path | None = None,
    constants: Constants | None = None,
    on_skip: Callable[[str, str], None] | None = None,
) -> Report:
    """Analyse every trial under ``path`` and write CSV, figures and report.md/report.html into ``out``.

    Bad trials are skipped with their reason (``on_skip`` hears each); ReportError if none is left.
    """
    path = Path(path)
    out = Path(out) if out is not None else (path if path.is_dir() else path.parent) / "analysis"
    k = constants or default_constants()
    dirs, skipped = discover(path)
    if on_skip is not None:
        for p, why in skipped:
            on_skip(p, why)
    trials: list[TrialMetrics] = []
    stats: list[FrameStats] = []
    for d in dirs:
        try:
            a = load_trial(d, k)
        except TrialError as exc:
            skipped.append((str(d), str(exc)))
            if on_skip is not None:
                on_skip(str(d), str(exc))
            continue
        trials.append(a.metrics)
        stats.append(a.stats)
    if not trials:
        raise ReportError(f"{path}: no trial could be analysed ({len(skipped)} skipped)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ReportError(f"{out}: cannot create the output directory ({exc.strerror})") from exc
    pooled = FrameStats.concat(stats)
    summary = summarize(pooled)
    groups = group(trials)
    report = Report(out, trials, skipped, groups, summary)
    report.csv["trials"] = write_csv(
        out / "trials.csv", TrialMetrics.columns(), ([getattr(t, c) for c in TrialMetrics.columns()] for t in trials)
    )
    names = [m[0] for m in METRICS] + ["stalls"]
    report.csv["summary"] = write_csv(
        out / "summary.csv",
        ["controller", "case", "trials", "successes"] + [f"{n}_{s}" for n in names for s in ("mean", "sd")],
        (
            [g.controller, g.case, g.trials, g.successes] + [v for n in names for v in (g.mean[n], g.sd[n])]
            for g in groups
        ),
    )
    report.csv["statistics"] = write_csv(out / "statistics.csv", STATS_HEADER, _stats_rows(summary))
    report.figures = _figures(out, groups, pooled, summary, k)
    report.markdown = out / "report.md"
    report.markdown.write_text(_markdown(report), encoding="utf-8")
    report.html = out / "report.html"
    report.html.write_text(_html(report), encoding="utf-8")
    return report
