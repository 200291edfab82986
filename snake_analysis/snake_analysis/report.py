"""A folder of trials: metrics per trial, mean ± s.d. per controller and case, S3.3 tests, CSV, figures, report."""

from __future__ import annotations

import csv
import html
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from snake_analysis import figures as fg
from snake_analysis import style
from snake_analysis.metrics import Constants
from snake_analysis.pictures import PictureError, trial_picture
from snake_analysis.stats import TESTS, Anova, FrameStats, Regression, StatsSummary, ideal_torque, summarize
from snake_analysis.trial import TrialAnalysis, TrialError, TrialMetrics, default_constants, load_trial
from snake_analysis.trialstats import (
    POOLED,
    Comparison,
    Fit,
    TrialStatsError,
    compare_success,
    compare_values,
    format_p,
    proportion,
)
from snake_core.names import slug

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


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

# the figures' y labels, in mathtext
AXIS_LABELS = {
    "success": r"success rate (%)",
    "clearance": r"clearance $\bar{d}$ (mm)",
    "max_torque": r"$\tau_\mathrm{max}$ (N$\cdot$m)",
    "max_total_current": r"$\max_t \sum_{j=1}^{9} |I_j|$ (A)",
    "propulsion": r"$\overline{\sum_k F_{r,x,k}}$ (N)",
    "energy": r"$E = \sum |I|\,V\,\Delta t$ (J)",
}


@dataclass(frozen=True)
class GroupSummary:
    """Mean and sample s.d. of each metric over the trials of one controller in one case (SI units)."""

    controller: str
    case: str
    trials: int
    successes: int
    mean: dict[str, float]
    sd: dict[str, float]
    values: dict[str, list[float]] = field(default_factory=dict)  # per-trial values behind mean and sd (SI)
    success_ci: tuple[float, float] = (math.nan, math.nan)  # Wilson 95 % CI of the success rate


@dataclass
class Report:
    """What analyze_folder wrote and computed."""

    out: Path
    trials: list[TrialMetrics]
    skipped: list[tuple[str, str]]  # (path, reason)
    groups: list[GroupSummary]
    stats: StatsSummary
    comparisons: list[Comparison] = field(default_factory=list)
    comparison_notes: list[str] = field(default_factory=list)
    figures: dict[str, Path] = field(default_factory=dict)
    pictures: dict[str, Path] = field(default_factory=dict)  # trial id -> side view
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
            values: dict[str, list[float]] = {}
            for name, *_ in METRICS:
                pool = [t for t in members if t.success == 1.0] if name == "energy" else members
                values[name] = [float(getattr(t, name)) for t in pool if math.isfinite(float(getattr(t, name)))]
                mean[name], sd[name] = _mean_sd(values[name])
            mean["stalls"], sd["stalls"] = _mean_sd(float(t.stalls) for t in members)
            values["stalls"] = [float(t.stalls) for t in members]
            wins = sum(t.success == 1.0 for t in members)
            known = sum(math.isfinite(t.success) for t in members)
            ci = (math.nan, math.nan)
            if known:
                p = proportion(wins, known)
                ci = (p.low, p.high)
            out.append(GroupSummary(c, k, len(members), wins, mean, sd, values, ci))
    return out


def compare(groups: list[GroupSummary]) -> tuple[list[Comparison], list[str]]:
    """Per-trial comparisons: controllers within each case, and cases within each controller."""
    out: list[Comparison] = []
    notes: list[str] = []
    by_case: dict[str, list[GroupSummary]] = {}
    by_ctrl: dict[str, list[GroupSummary]] = {}
    for g in groups:
        by_case.setdefault(g.case, []).append(g)
        by_ctrl.setdefault(g.controller, []).append(g)
    plans = [(f"case {k}", {fg.canonical(g.controller): g for g in gs}) for k, gs in by_case.items()]
    plans += [(f"controller {fg.canonical(c)}", {f"case {g.case}": g for g in gs}) for c, gs in by_ctrl.items()]
    for within, members in plans:
        if len(members) < 2:
            continue
        try:
            out.append(compare_success(within, {n: (g.successes, len(g.values["stalls"])) for n, g in members.items()}))
        except TrialStatsError as exc:
            notes.append(str(exc))
        for name, *_ in METRICS[1:]:
            try:
                out.append(compare_values(name, within, {n: g.values[name] for n, g in members.items()}))
            except TrialStatsError as exc:
                notes.append(str(exc))
    return out, notes


def _bar_data(groups: list[GroupSummary], metric: str, trials: list[TrialMetrics]) -> fg.BarData:
    ctrl = fg.order_controllers([g.controller for g in groups])
    cases = fg.order_cases([g.case for g in groups])
    if metric == "success":
        values = {(t.controller, t.case): [] for t in trials}  # type: dict[tuple[str, str], list[float]]
        for t in trials:
            if math.isfinite(t.success):
                values[(t.controller, t.case)].append(t.success)
    else:
        values = {(g.controller, g.case): list(g.values[metric]) for g in groups}
    ran = frozenset((g.controller, g.case) for g in groups)
    return fg.BarData(ctrl, cases, values, ran, rate=metric == "success")


def write_csv(path: Path, header: list[str], rows: Iterable[Sequence[object]]) -> Path:
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path


STATS_HEADER = ["test", "method", "slope", "intercept", "stderr", "r2", "p", "p_text", "dof", "n", "trials", "F"]


def _stats_rows(s: StatsSummary) -> list[list[str | float]]:
    """statistics.csv: each S3.3 test by the paper's frame-pooled form and by trial (mixed model, cluster-robust)."""
    rows: list[list[str | float]] = []
    nan = math.nan
    regs: list[Regression | None] = [s.suspended_force, s.suspended_torque, s.torque_force]
    for name, r in zip(TESTS[:3], regs, strict=True):
        if r is None:
            rows.append([name, POOLED, *[nan] * 5, "", nan, nan, nan, nan])
        else:
            rows.append([name, POOLED, r.slope, r.intercept, r.stderr, r.r2, r.p, format_p(r.p), r.dof, r.n, nan, nan])
        rows += _fit_rows(name, s.by_trial.get(name, []))
    avs: list[Anova | None] = [s.slope_max_force, s.slope_steepest]
    for name, a in zip(TESTS[3:], avs, strict=True):
        method = "frame-pooled one-way ANOVA (as the paper)"
        if a is None:
            rows.append([name, method, *[nan] * 5, "", nan, nan, nan, nan])
        else:
            rows.append([name, method, nan, nan, nan, nan, a.p, format_p(a.p), a.dof_within, sum(a.counts), nan, a.f])
        rows += _fit_rows(name, s.by_trial.get(name, []))
    return rows


def _fit_rows(name: str, found: list[Fit]) -> list[list[str | float]]:
    return [
        [
            name,
            f.method,
            f.slope,
            f.intercept,
            f.stderr,
            math.nan,
            f.p,
            format_p(f.p),
            _int(f.dof),
            f.n,
            f.groups,
            math.nan,
        ]
        for f in found
        if f.method != POOLED
    ]


def _int(x: float) -> float | int:
    return int(x) if math.isfinite(x) and x == int(x) else x


COMPARISON_HEADER = ["metric", "within", "kind", "groups", "n", "test", "statistic", "p", "p_holm", "assumptions"]


def _comparison_rows(comps: list[Comparison]) -> list[list[str | float]]:
    rows: list[list[str | float]] = []
    for c in comps:
        groups = " | ".join(c.groups)
        counts = " | ".join(str(n) for n in c.counts)
        rows.append([c.metric, c.within, "omnibus", groups, counts, c.test, c.statistic, c.p, math.nan, c.assumptions])
        for pw in c.pairwise:
            rows.append(
                [
                    c.metric,
                    c.within,
                    "pairwise",
                    f"{pw.a} vs {pw.b}",
                    "",
                    c.pairwise_test,
                    pw.statistic,
                    pw.p,
                    pw.p_holm,
                    "",
                ]
            )
    return rows


def _trial_means(values: FloatArray, trial: NDArray[np.int64], mask: BoolArray) -> FloatArray:
    """Each trial's mean of ``values`` over the frames in ``mask`` (NaN for a trial with none)."""
    out = []
    for t in np.unique(trial):
        v = values[(trial == t) & mask]
        v = v[np.isfinite(v)]
        out.append(float(v.mean()) if v.size else math.nan)
    return np.asarray(out)


def _figures(
    out: Path,
    groups: list[GroupSummary],
    trials: list[TrialMetrics],
    pooled: FrameStats,
    trial: NDArray[np.int64],
    s: StatsSummary,
    k: Constants,
) -> dict[str, Path]:
    figs: dict[str, Path] = {}
    for name, title, _unit, scale in METRICS:
        figs[name] = fg.bar_chart(
            _bar_data(groups, name, trials), title, AXIS_LABELS[name], out / f"bar_{name}.png", scale
        )
    links = "links in the longest suspended section"
    ends = r"$F_{r,z}$ at its two end wheels (N)"
    figs["suspended_no_contact"] = fg.hist2d(
        pooled.suspended_links_force,
        pooled.end_force_force,
        s.suspended_force,
        links,
        ends,
        "Suspended section, criterion 1 (no inner contact force)",
        out / "hist_suspended_no_contact.png",
        integer_x=True,
        fits=s.by_trial.get(TESTS[0], []),
    )
    figs["suspended_negative_torque"] = fg.hist2d(
        pooled.suspended_links_torque,
        pooled.end_force_torque,
        s.suspended_torque,
        links,
        ends,
        "Suspended section, criterion 2 (inner torques negative)",
        out / "hist_suspended_negative_torque.png",
        integer_x=True,
        fits=s.by_trial.get(TESTS[1], []),
    )
    fz = pooled.nearest_force[np.isfinite(pooled.nearest_force)]
    gx = np.linspace(0.0, float(fz.max()) if fz.size and fz.max() > 0 else 10.0, 20)
    weight = k.link_mass * 9.81
    reference = [(rf"ideal, $n_f = n_b = {n}$", gx, ideal_torque(gx, n, n, k.link_length, weight)) for n in (1, 2, 4)]
    figs["torque_force"] = fg.hist2d(
        pooled.nearest_force,
        pooled.max_torque,
        s.torque_force,
        r"$F_{r,z}$ on the wheel at the joint (N)",
        r"maximum joint torque $\tau$ (N$\cdot$m)",
        "Maximum joint torque vs nearest-wheel vertical force",
        out / "hist_torque_force.png",
        reference=reference,
        fits=s.by_trial.get(TESTS[2], []),
    )
    for key, values, result, test, title in (
        (
            "slope_max_force",
            pooled.slope_max_force,
            s.slope_max_force,
            TESTS[3],
            "Slope under the largest vertical force",
        ),
        ("slope_steepest", pooled.slope_steepest, s.slope_steepest, TESTS[4], "Steepest downhill in contact"),
    ):
        means = (_trial_means(values, trial, pooled.moving), _trial_means(values, trial, ~pooled.moving))
        figs[key] = fg.violins(
            values[pooled.moving],
            values[~pooled.moving],
            result,
            title,
            out / f"violin_{key}.png",
            trial_means=means,
            fits=s.by_trial.get(test, []),
        )
    return figs


def number(x: float, sig: int = 3) -> str:
    """A number for a table: ``sig`` significant digits, never in exponent form between 1e-3 and 1e6."""
    if not math.isfinite(x):
        return "—"
    if x == 0:
        return "0"
    mag = math.floor(math.log10(abs(x)))
    if mag < -3 or mag >= 6:
        return f"{x:.{sig - 1}e}"
    decimals = max(0, sig - 1 - mag)
    return f"{x:.{decimals}f}"


def quantity(x: float, unit: str, sig: int = 3) -> str:
    """A number with its unit, e.g. '1672 J', '12.3 mm'; '—' when unknown."""
    text = number(x, sig)
    return text if text == "—" or not unit else f"{text} {unit}"


def _pm(g: GroupSummary, name: str, scale: float, unit: str) -> str:
    if name == "success":
        lo, hi = g.success_ci
        rate = 100.0 * g.successes / g.trials if g.trials else math.nan
        if not math.isfinite(lo):
            return "—"
        return f"{g.successes}/{g.trials} = {number(rate)} % [{number(100 * lo)}, {number(100 * hi)}]"
    m, s = g.mean[name] * scale, g.sd[name] * scale
    n = len(g.values.get(name, []))
    if not math.isfinite(m):
        return "—"
    text = quantity(m, unit) if not math.isfinite(s) else f"{number(m)} ± {quantity(s, unit, 2)}"
    return f"{text} (n={n})"


def _provenance_rows(report: Report) -> tuple[list[str], list[list[str]]]:
    head = ["trial", "constants from", "k_τ (N·m/A)", "config digest", "commit", "seeds"]
    rows = [
        [
            t.trial_id,
            t.constants_from,
            number(t.torque_constant),
            t.config_digest or "—",
            t.git_describe or "—",
            t.seeds or "—",
        ]
        for t in report.trials
    ]
    return head, rows


def provenance_lines(report: Report) -> list[str]:
    """Plain sentences on where the numbers came from, and a warning for bags without provenance."""
    lines = []
    commits = sorted({t.git_describe for t in report.trials if t.git_describe})
    digests = sorted({t.config_digest for t in report.trials if t.config_digest})
    from_bag = [t for t in report.trials if t.constants_from == "bag"]
    shipped = [t for t in report.trials if t.constants_from == "shipped config"]
    lines.append(
        f"Robot constants (k_τ, supply voltage, wheel radius, friction, link length and mass) were read from "
        f"the config recorded in each bag for {len(from_bag)} of {len(report.trials)} trials, never from the "
        "config shipped with this analysis."
    )
    if shipped:
        lines.append(
            f"WARNING: {len(shipped)} trial(s) were recorded before bags carried their config and were analysed "
            "with the shipped config's constants: " + ", ".join(t.trial_id for t in shipped) + "."
        )
    lines.append("Commit(s): " + (", ".join(commits) if commits else "not recorded") + ".")
    lines.append("Config digest(s): " + (", ".join(digests) if digests else "not recorded") + ".")
    return lines


def not_run(report: Report) -> str:
    """The controller x case cells of the grid that have no trial (drawn 'n/a' in the figures)."""
    ctrl = fg.order_controllers([g.controller for g in report.groups])
    cases = fg.order_cases([g.case for g in report.groups])
    ran = {(g.controller, g.case) for g in report.groups}
    missing = [f"{fg.canonical(c)} in case {k}" for c in ctrl for k in cases if (c, k) not in ran]
    return "Not run: " + (", ".join(missing) if missing else "none (every controller ran in every case)") + "."


def _tables(report: Report) -> list[tuple[str, list[str], list[list[str]]]]:
    summary_head = ["controller", "case", "trials", *[t for _, t, _, _ in METRICS], "stalls"]
    summary_rows = [
        [
            fg.canonical(g.controller),
            g.case,
            str(g.trials),
            *[_pm(g, n, sc, u) for n, _, u, sc in METRICS],
            _pm(g, "stalls", 1, ""),
        ]
        for g in report.groups
    ]
    stat_head = ["test", "method", "slope", "r²", "P", "dof", "frames", "trials", "F"]
    stat_rows = [
        [
            str(r[0]),
            str(r[1]),
            number(float(r[2]), 4),
            number(float(r[5])),
            str(r[7]) or "—",
            number(float(r[8]), 6),
            number(float(r[9]), 9),
            number(float(r[10]), 6),
            number(float(r[11])),
        ]
        for r in _stats_rows(report.stats)
    ]
    comp_head = ["metric", "within", "groups (n)", "test", "statistic", "P", "assumptions checked"]
    comp_rows = [
        [
            c.metric,
            c.within,
            ", ".join(f"{g} ({n})" for g, n in zip(c.groups, c.counts, strict=True)),
            c.test,
            number(c.statistic),
            format_p(c.p),
            c.assumptions,
        ]
        for c in report.comparisons
    ]
    pair_head = ["metric", "within", "pair", "test", "P (Holm)"]
    pair_rows = [
        [c.metric, c.within, f"{p.a} vs {p.b}", c.pairwise_test, format_p(p.p_holm)]
        for c in report.comparisons
        for p in c.pairwise
        if p.p_holm < 0.05
    ]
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
            number(t.clearance * 1000),
            number(t.max_torque),
            number(t.max_total_current),
            number(t.propulsion),
            number(t.energy),
            str(t.stalls),
            t.notes,
        ]
        for t in report.trials
    ]
    prov_head, prov_rows = _provenance_rows(report)
    return [
        (
            "Per controller and case (S3.1, S4.1, S4.2): success k/n with its Wilson 95 % CI; mean ± s.d. (n trials)",
            summary_head,
            summary_rows,
        ),
        ("Comparisons between controllers and cases (one value per trial)", comp_head, comp_rows),
        ("Pairwise differences significant after Holm's correction (P < 0.05)", pair_head, pair_rows),
        ("Statistics of S3.3: the paper's frame-pooled form and by trial", stat_head, stat_rows),
        ("Trials", trial_head, trial_rows),
        ("Provenance of each trial", prov_head, prov_rows),
    ]


STATS_NOTE = (
    "The paper pools every 60 Hz frame of every trial as an independent sample; frames of one trial are "
    "strongly correlated, so its P values (rows 'frame-pooled') are anti-conservative, far too small. The "
    "rows 'mixed model' (random intercept per trial, REML, Wald z test) and 'cluster-robust' (OLS, CR1 "
    "errors by trial, t test on trials − 1 dof) count the trial as the unit; read those. Where x varies within "
    "a trial (section length, moving vs stuck) a random intercept does not model the serial correlation of "
    "neighbouring frames, so the mixed model can still be anti-conservative there: the cluster-robust row, "
    "valid for any correlation within a trial, is the conservative one. For the moving-vs-stuck tests the "
    "slope is the difference of mean slopes (rad), moving minus stuck."
)

COMPARISON_NOTE = (
    "Each comparison uses one value per trial. The test is chosen from the assumptions, which are checked: "
    "Shapiro-Wilk normality per group (n ≥ 3) and Levene equal variance; one-way ANOVA when both hold, Welch's "
    "ANOVA when only normality holds, Kruskal-Wallis otherwise (including groups too small to check). Success "
    "counts: Fisher's exact test (two groups) or chi-square (more; flagged when an expected count is below 5)."
)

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

BAR_CAPTION = (
    "Bars: mean over trials (success: rate); whiskers ±1 s.d. as in the paper (success: Wilson 95 % CI); "
    "points: one trial each; n above each bar; 'n/a': controller and case never run; 'n=0': run, but no trial "
    "has a value (energy counts successful trials only). Vector versions: the .pdf and .svg beside each .png."
)


def _sections(
    report: Report,
) -> list[tuple[str, list[str], list[tuple[str, list[str], list[list[str]]]], list[tuple[str, Path]]]]:
    """(heading, paragraphs, tables, images) in the order the report shows them."""
    tables = _tables(report)
    bars = [(FIGURE_TITLES[k], p) for k, p in report.figures.items() if k in dict((m[0], 0) for m in METRICS)]
    s33 = [(FIGURE_TITLES.get(k, k), p) for k, p in report.figures.items() if k not in dict((m[0], 0) for m in METRICS)]
    pics = [(f"Trial {tid}", p) for tid, p in report.pictures.items()]
    return [
        ("Provenance", provenance_lines(report), [tables[5]], []),
        ("Results per controller and case", [not_run(report)], [tables[0]], []),
        ("Figures: metrics (Fig. 7 style)", [BAR_CAPTION], [], bars),
        ("Comparisons", [COMPARISON_NOTE, *report.comparison_notes], tables[1:3], []),
        ("Statistics of S3.3", [STATS_NOTE, *report.stats.notes], [tables[3]], s33),
        (
            "Trial pictures",
            [
                f"The first trial of each controller (then of further cases, {MAX_PICTURES} at most), seen from the robot's left side with the head on the "
                "left (docs/conventions.md): forward (+x) is to the left. Arrows: the terrain reaction force F_r on "
                "each wheel (S3.2), coloured by its magnitude; times on the trial clock (s since the analysed span began)."
            ],
            [],
            pics,
        ),
        ("Trials", [], [tables[4]], []),
    ]


def _markdown(report: Report) -> str:
    lines = ["# Trial analysis", "", f"{len(report.trials)} trials analysed, {len(report.skipped)} skipped.", ""]
    if report.skipped:
        lines += ["## Skipped", ""] + [f"- `{p}`: {why}" for p, why in report.skipped] + [""]
    for heading, paragraphs, tables, images in _sections(report):
        lines += [f"## {heading}", ""]
        lines += [p for para in paragraphs for p in (para, "")]
        for title, head, rows in tables:
            lines += [f"### {title}", "", _md_table(head, rows) if rows else "(none)", ""]
        for title, path in images:
            lines += [f"### {title}", "", f"![{title}]({path.name})", ""]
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
        "td,th{border:1px solid #ccc;padding:2px 6px}img{max-width:100%}p.warn{color:#a00}</style></head><body>",
        f"<h1>Trial analysis</h1><p>{len(report.trials)} trials analysed, {len(report.skipped)} skipped.</p>",
    ]
    if report.skipped:
        parts.append(
            "<h2>Skipped</h2><ul>"
            + "".join(f"<li><code>{e(p)}</code>: {e(w)}</li>" for p, w in report.skipped)
            + "</ul>"
        )

    def table(title: str, head: list[str], rows: list[list[str]]) -> str:
        th = "".join(f"<th>{e(h)}</th>" for h in head)
        trs = "".join("<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in rows)
        return f"<h3>{e(title)}</h3>" + (f"<table><tr>{th}</tr>{trs}</table>" if rows else "<p>(none)</p>")

    for heading, paragraphs, tables, images in _sections(report):
        parts.append(f"<h2>{e(heading)}</h2>")
        parts += [f"<p class='{'warn' if p.startswith('WARNING') else 'p'}'>{e(p)}</p>" for p in paragraphs]
        parts += [table(*t) for t in tables]
        parts += [f"<h3>{e(title)}</h3><img src='{e(path.name)}' alt='{e(title)}'>" for title, path in images]
    parts.append("</body></html>")
    return "\n".join(parts)


def analyze_folder(
    path: Path,
    out: Path | None = None,
    constants: Constants | None = None,
    on_skip: Callable[[str, str], None] | None = None,
    pictures: bool = True,
    formats: tuple[str, ...] = style.FORMATS,
) -> Report:
    """Analyse every trial under ``path`` and write CSV, figures and report.md/report.html into ``out``.

    Each trial is analysed with the constants of the config recorded in its bag (``constants``
    overrides that). Bad trials are skipped with their reason (``on_skip`` hears each); ReportError if
    none is left. ``pictures`` draws side views of the first trial of each controller (MAX_PICTURES at most);
    ``formats`` are the figure files written (the PNG always, the report embeds it).
    """
    try:
        style.set_formats(formats)
    except ValueError as exc:
        raise ReportError(str(exc)) from exc
    path = Path(path)
    out = Path(out) if out is not None else (path if path.is_dir() else path.parent) / "analysis"
    dirs, skipped = discover(path)
    if on_skip is not None:
        for p, why in skipped:
            on_skip(p, why)
    trials: list[TrialMetrics] = []
    stats: list[FrameStats] = []
    first: dict[tuple[str, str], TrialAnalysis] = {}
    for d in dirs:
        try:
            a = load_trial(d, constants)
        except TrialError as exc:
            skipped.append((str(d), str(exc)))
            if on_skip is not None:
                on_skip(str(d), str(exc))
            continue
        trials.append(a.metrics)
        stats.append(a.stats)
        first.setdefault((a.metrics.controller, a.metrics.case), a)
    if not trials:
        raise ReportError(f"{path}: no trial could be analysed ({len(skipped)} skipped)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ReportError(f"{out}: cannot create the output directory ({exc.strerror})") from exc
    pooled = FrameStats.concat(stats)
    trial = np.concatenate([np.full(st.moving.size, i, dtype=np.int64) for i, st in enumerate(stats)])
    summary = summarize(pooled, trial)
    groups = group(trials)
    comparisons, comparison_notes = compare(groups)
    report = Report(out, trials, skipped, groups, summary, comparisons, comparison_notes)
    report.csv["trials"] = write_csv(
        out / "trials.csv", TrialMetrics.columns(), ([getattr(t, c) for c in TrialMetrics.columns()] for t in trials)
    )
    names = [m[0] for m in METRICS] + ["stalls"]
    report.csv["summary"] = write_csv(
        out / "summary.csv",
        ["controller", "case", "trials", "successes", "success_ci_low", "success_ci_high"]
        + [f"{n}_{s}" for n in names for s in ("mean", "sd", "n")],
        (
            [g.controller, g.case, g.trials, g.successes, *g.success_ci]
            + [v for n in names for v in (g.mean[n], g.sd[n], len(g.values.get(n, [])))]
            for g in groups
        ),
    )
    report.csv["statistics"] = write_csv(out / "statistics.csv", STATS_HEADER, _stats_rows(summary))
    report.csv["comparisons"] = write_csv(out / "comparisons.csv", COMPARISON_HEADER, _comparison_rows(comparisons))
    k = constants or next((a.constants for a in first.values() if a.constants is not None), None) or default_constants()
    report.figures = _figures(out, groups, trials, pooled, trial, summary, k)
    if pictures:
        report.pictures = _pictures(out, first)
    report.markdown = out / "report.md"
    report.markdown.write_text(_markdown(report), encoding="utf-8")
    report.html = out / "report.html"
    report.html.write_text(_html(report), encoding="utf-8")
    return report


MAX_PICTURES = 8


def _pictures(out: Path, first: dict[tuple[str, str], TrialAnalysis], limit: int = MAX_PICTURES) -> dict[str, Path]:
    """Side views of the first trial of each controller (its first case), then of further cells, up to ``limit``."""
    drawn: dict[str, Path] = {}
    ctrl = fg.order_controllers([c for c, _ in first])
    cases = fg.order_cases([k for _, k in first])
    cells = sorted(first, key=lambda ck: (ctrl.index(ck[0]), cases.index(ck[1])))
    leads = [next(c for c in cells if c[0] == name) for name in ctrl]
    for key in [*leads, *[c for c in cells if c not in leads]][:limit]:
        a = first[key]
        m = a.metrics
        if a.constants is None:
            continue
        title = f"{fg.canonical(m.controller)}, case {m.case}, trial {m.trial_id}: {m.outcome or 'outcome unknown'}"
        try:
            drawn[m.trial_id] = trial_picture(
                a.frames, a.forces, a.profile, a.constants.wheel_radius, title, out / f"trial_{slug(m.trial_id)}.png"
            )
        except PictureError:
            continue
    return drawn
