"""Statistics at the level of the trial: success-rate CIs, controller and case comparisons, S3.3 fits grouped by trial.

Frames of one trial are not independent samples: neighbouring 60 Hz frames share the trial's
conformation, terrain case and seed. The S3.3 regressions are therefore fitted three ways (the paper's
frame-pooled form, a mixed model with a random intercept per trial, OLS with cluster-robust errors by
trial) and the comparisons between controllers and cases use one summary value per trial.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import combinations
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats as sps

FloatArray = NDArray[np.float64]

ALPHA = 0.05
P_FLOOR = 1e-300  # below this a double's P value is an underflow, not a number


class TrialStatsError(Exception):
    """Too little data, or data of the wrong shape, for a trial-level test."""


def format_p(p: float) -> str:
    """A P value as text: 'P < 1e-300' where it underflows, 3 significant digits otherwise."""
    if not math.isfinite(p):
        return "P = n/a"
    if p < P_FLOOR:
        return "P < 1e-300"
    if p < 1e-3:
        return f"P = {p:.2e}"
    return f"P = {p:.3f}"


@dataclass(frozen=True)
class Proportion:
    """A success rate k/n with its 95 % confidence interval."""

    k: int
    n: int
    rate: float
    low: float
    high: float
    method: str  # "wilson" or "exact" (Clopper-Pearson)


def proportion(k: int, n: int, method: str = "wilson", confidence: float = 0.95) -> Proportion:
    """k successes of n trials, with the Wilson score (default) or exact Clopper-Pearson interval."""
    if n <= 0 or not 0 <= k <= n:
        raise TrialStatsError(f"a success rate needs 0 <= k <= n and n > 0, got k={k}, n={n}")
    ci = sps.binomtest(k, n).proportion_ci(confidence_level=confidence, method=method)
    return Proportion(k, n, k / n, float(ci.low), float(ci.high), method)


# ---------------------------------------------------------------------------------------------------
# Comparisons between groups of trials (controllers within a case, or cases within a controller)


@dataclass(frozen=True)
class Pairwise:
    a: str
    b: str
    statistic: float
    p: float
    p_holm: float  # Holm-adjusted over the pairs of one comparison


@dataclass(frozen=True)
class Comparison:
    """One omnibus test between groups of per-trial values, the assumptions checked, and pairwise tests."""

    metric: str
    within: str  # e.g. "case i" or "controller P+HC"
    groups: tuple[str, ...]
    counts: tuple[int, ...]
    test: str  # the omnibus test's name
    statistic: float
    p: float
    assumptions: str  # what was checked and found, in words
    pairwise: tuple[Pairwise, ...]
    pairwise_test: str


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm's step-down adjustment (family-wise error), in the order given."""
    m = len(pvalues)
    order = sorted(range(m), key=lambda i: pvalues[i])
    adjusted = [0.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * pvalues[i]))
        adjusted[i] = running
    return adjusted


def _normal(values: FloatArray) -> tuple[bool | None, float]:
    """Shapiro-Wilk: (looks normal, P); None when n < 3 or the values are all equal (not testable)."""
    if values.size < 3 or np.ptp(values) == 0:
        return None, math.nan
    p = float(sps.shapiro(values).pvalue)
    return p > ALPHA, p


def compare_values(metric: str, within: str, groups: Mapping[str, Sequence[float]]) -> Comparison:
    """Compare per-trial values of ``metric`` between groups, choosing the test from the checked assumptions.

    Every group with n >= 3 is tested for normality (Shapiro-Wilk) and all for equal variance (Levene,
    median-centred). Normal with equal variances: one-way ANOVA, pairwise Student t. Normal with unequal
    variances: Welch's ANOVA, pairwise Welch t. Otherwise (a group not normal, or too small to check):
    Kruskal-Wallis, pairwise Mann-Whitney U. Pairwise P values are Holm-adjusted.
    """
    clean = {g: np.asarray([v for v in vals if math.isfinite(v)], dtype=float) for g, vals in groups.items()}
    clean = {g: v for g, v in clean.items() if v.size > 0}
    if len(clean) < 2 or sum(v.size for v in clean.values()) < len(clean) + 1:
        sizes = {g: v.size for g, v in clean.items()}
        raise TrialStatsError(f"{metric} within {within}: needs 2 or more groups and a repeat, got {sizes}")
    names = tuple(clean)
    values = [clean[g] for g in names]
    if np.ptp(np.concatenate(values)) == 0:
        raise TrialStatsError(f"{metric} within {within}: every trial has the same value")
    checks = {g: _normal(v) for g, v in clean.items()}
    untestable = [g for g, (ok, _) in checks.items() if ok is None]
    not_normal = [g for g, (ok, _) in checks.items() if ok is False]
    enough = all(v.size >= 2 for v in values)
    lev_p = math.nan
    if enough:
        with np.errstate(invalid="ignore", divide="ignore"):  # every deviation equal: Levene is undefined (NaN)
            lev_p = float(sps.levene(*values, center="median").pvalue)
    equal_var = math.isfinite(lev_p) and lev_p > ALPHA
    words = []
    if untestable:
        words.append("normality not testable for " + ", ".join(untestable) + " (n < 3 or constant)")
    if not_normal:
        words.append("Shapiro-Wilk rejects normality for " + ", ".join(not_normal))
    tested = [f"{g} P={p:.2g}" for g, (ok, p) in checks.items() if ok]
    if tested:
        words.append("Shapiro-Wilk consistent with normal for " + ", ".join(tested))
    words.append(f"Levene P={lev_p:.2g}" if math.isfinite(lev_p) else "Levene not testable (a group of 1)")
    if not untestable and not not_normal and enough:
        if equal_var:
            test, stat, p = "one-way ANOVA", *_f_oneway(values)
            pair_test = "Student t"
            pair = [sps.ttest_ind(clean[a], clean[b]) for a, b in combinations(names, 2)]
        else:
            test, stat, p = "Welch's ANOVA", *_welch_anova(values)
            pair_test = "Welch t"
            pair = [sps.ttest_ind(clean[a], clean[b], equal_var=False) for a, b in combinations(names, 2)]
    else:
        res = sps.kruskal(*values)
        test, stat, p = "Kruskal-Wallis H", float(res.statistic), float(res.pvalue)
        pair_test = "Mann-Whitney U (two-sided)"
        pair = [sps.mannwhitneyu(clean[a], clean[b], alternative="two-sided") for a, b in combinations(names, 2)]
    raw = [float(r.pvalue) for r in pair]
    adj = holm(raw)
    pairs = tuple(
        Pairwise(a, b, float(r.statistic), pr, pa)
        for (a, b), r, pr, pa in zip(combinations(names, 2), pair, raw, adj, strict=True)
    )
    return Comparison(
        metric, within, names, tuple(v.size for v in values), test, stat, p, "; ".join(words), pairs, pair_test
    )


def _f_oneway(values: list[FloatArray]) -> tuple[float, float]:
    res = sps.f_oneway(*values)
    return float(res.statistic), float(res.pvalue)


def _welch_anova(values: list[FloatArray]) -> tuple[float, float]:
    """Welch's heteroscedastic one-way ANOVA (Welch 1951)."""
    n = np.array([v.size for v in values], dtype=float)
    m = np.array([v.mean() for v in values])
    var = np.array([v.var(ddof=1) for v in values])
    if np.any(var == 0):
        var = np.where(var == 0, np.finfo(float).tiny, var)
    w = n / var
    k = len(values)
    grand = float(np.sum(w * m) / np.sum(w))
    a = float(np.sum(w * (m - grand) ** 2) / (k - 1))
    lam = float(np.sum((1 - w / w.sum()) ** 2 / (n - 1)))
    b = 1 + 2 * (k - 2) / (k**2 - 1) * lam
    f = a / b
    df2 = (k**2 - 1) / (3 * lam)
    return f, float(sps.f.sf(f, k - 1, df2))


def compare_success(within: str, groups: Mapping[str, tuple[int, int]]) -> Comparison:
    """Success counts (k, n) between groups: Fisher's exact test for two, chi-square for more.

    The chi-square approximation is flagged when an expected count is below 5; the pairwise tests are
    always Fisher's exact (2x2), Holm-adjusted.
    """
    names = tuple(g for g, (_, n) in groups.items() if n > 0)
    if len(names) < 2:
        raise TrialStatsError(f"success within {within}: needs 2 or more groups with trials")
    table = np.array([[groups[g][0], groups[g][1] - groups[g][0]] for g in names], dtype=float)
    counts = tuple(int(groups[g][1]) for g in names)
    pair = [sps.fisher_exact(table[[i, j]]) for i, j in combinations(range(len(names)), 2)]
    raw = [float(r.pvalue) for r in pair]
    adj = holm(raw)
    pairs = tuple(
        Pairwise(a, b, float(r.statistic), pr, pa)
        for (a, b), r, pr, pa in zip(combinations(names, 2), pair, raw, adj, strict=True)
    )
    if table[:, 0].sum() in (0, table.sum()):
        stat, p, words, test = math.nan, 1.0, "every trial has the same outcome", "none (no variation)"
    elif len(names) == 2:
        stat, p = pairs[0].statistic, pairs[0].p
        test, words = "Fisher's exact", "exact: no large-sample assumption"
    else:
        res = sps.chi2_contingency(table, correction=False)
        stat, p, test = float(res.statistic), float(res.pvalue), "chi-square test of independence"
        low = float(np.min(res.expected_freq))
        words = f"smallest expected count {low:.1f}" + (" (< 5: the approximation is doubtful)" if low < 5 else "")
    return Comparison("success", within, names, counts, test, stat, p, words, pairs, "Fisher's exact")


# ---------------------------------------------------------------------------------------------------
# S3.3 regressions with the trial as the group


@dataclass(frozen=True)
class Fit:
    """Slope of y on x by one method; ``level`` says what counts as one sample."""

    method: str  # "frame-pooled OLS (paper)", "mixed model, random intercept per trial", "OLS, cluster-robust by trial"
    slope: float
    intercept: float
    stderr: float
    p: float
    dof: float  # residual dof (pooled), clusters - 1 (cluster-robust), NaN for the mixed model's z test
    n: int  # frames
    groups: int  # trials
    note: str = ""


POOLED = "frame-pooled OLS (as the paper)"
MIXED = "mixed model, random intercept per trial"
CLUSTER = "OLS, cluster-robust SE by trial"


def _finite(x: FloatArray, y: FloatArray, g: NDArray[Any]) -> tuple[FloatArray, FloatArray, NDArray[Any]]:
    ok = np.isfinite(x) & np.isfinite(y)
    return np.asarray(x, dtype=float)[ok], np.asarray(y, dtype=float)[ok], np.asarray(g)[ok]


def _grouped(
    x: FloatArray, y: FloatArray, groups: NDArray[Any], what: str
) -> tuple[FloatArray, FloatArray, NDArray[np.intp], int]:
    """Finite (x, y) pairs, their trial codes 0..G-1 and G; TrialStatsError when too few for ``what``."""
    xs, ys, gs = _finite(x, y, groups)
    labels, codes = np.unique(gs, return_inverse=True)
    if labels.size < 3:
        raise TrialStatsError(f"{what} needs 3 or more trials, got {labels.size}")
    if xs.size < 3 or np.ptp(xs) == 0:
        raise TrialStatsError(f"a regression needs 3 or more frames with varying x, got {xs.size}")
    return xs, ys, codes.astype(np.intp), int(labels.size)


def pooled_fit(x: FloatArray, y: FloatArray, groups: NDArray[Any]) -> Fit:
    """The paper's form: every frame an independent sample (scipy.stats.linregress)."""
    xs, ys, gs = _finite(x, y, groups)
    if xs.size < 3 or np.ptp(xs) == 0:
        raise TrialStatsError(f"a regression needs 3 or more frames with varying x, got {xs.size}")
    r = sps.linregress(xs, ys)
    return Fit(
        POOLED,
        float(r.slope),
        float(r.intercept),
        float(r.stderr),
        float(r.pvalue),
        float(xs.size - 2),
        int(xs.size),
        len(set(gs.tolist())),
    )


def cluster_fit(x: FloatArray, y: FloatArray, groups: NDArray[Any]) -> Fit:
    """OLS with cluster-robust (CR1) standard errors by trial; t test on clusters - 1 dof."""
    import statsmodels.api as sm

    xs, ys, codes, n_groups = _grouped(x, y, groups, "cluster-robust errors")
    res = sm.OLS(ys, sm.add_constant(xs, has_constant="add")).fit(
        cov_type="cluster", cov_kwds={"groups": codes}, use_t=True
    )
    note = "few clusters: the t test on G-1 dof is approximate" if n_groups < 10 else ""
    return Fit(
        CLUSTER,
        float(res.params[1]),
        float(res.params[0]),
        float(res.bse[1]),
        float(res.pvalues[1]),
        float(n_groups - 1),
        int(xs.size),
        int(n_groups),
        note,
    )


def mixed_fit(x: FloatArray, y: FloatArray, groups: NDArray[Any]) -> Fit:
    """Linear mixed model y = a + b x + u_trial + e (REML, statsmodels MixedLM); Wald z test of b."""
    import statsmodels.api as sm
    from statsmodels.tools.sm_exceptions import ConvergenceWarning

    xs, ys, codes, n_groups = _grouped(x, y, groups, "a mixed model")
    notes = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            res = sm.MixedLM(ys, sm.add_constant(xs, has_constant="add"), groups=codes).fit(reml=True)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise TrialStatsError(f"the mixed model could not be fitted ({exc})") from exc
    for w in caught:
        if issubclass(w.category, ConvergenceWarning) or "singular" in str(w.message).lower():
            notes.append(str(w.message).split("\n")[0])
    if float(np.asarray(res.cov_re).ravel()[0]) <= 1e-12 * max(float(res.scale), 1e-300):
        notes.append("trial variance estimated at zero (boundary)")
    p = float(res.pvalues[1])
    if not math.isfinite(p):
        raise TrialStatsError("the mixed model gave no P value (" + "; ".join(notes or ["singular fit"]) + ")")
    return Fit(
        MIXED,
        float(res.fe_params[1]),
        float(res.fe_params[0]),
        float(res.bse_fe[1]),
        p,
        math.nan,
        int(xs.size),
        int(n_groups),
        "; ".join(dict.fromkeys(notes)),
    )


def fits(x: FloatArray, y: FloatArray, groups: NDArray[Any]) -> tuple[list[Fit], list[str]]:
    """The three fits of y on x; a fit that cannot be made is left out with the reason."""
    out: list[Fit] = []
    notes: list[str] = []
    for f in (pooled_fit, mixed_fit, cluster_fit):
        try:
            out.append(f(x, y, groups))
        except TrialStatsError as exc:
            notes.append(str(exc))
    return out, notes
