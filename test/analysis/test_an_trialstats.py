"""Trial-level statistics against statsmodels/scipy on synthetic campaigns with known effects and trial effects."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from snake_analysis.trialstats import (
    cluster_fit,
    compare_success,
    compare_values,
    format_p,
    holm,
    mixed_fit,
    pooled_fit,
    proportion,
)


def campaign(
    rng: np.random.Generator, slope: float, trials: int = 12, frames: int = 60, trial_sd: float = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frames of ``trials`` trials: x mostly set per trial (its conformation), y with a random intercept per trial.

    y = 1 + slope x + u_trial + e, u ~ N(0, trial_sd), e ~ N(0, 0.3): frames of one trial share u, so they are
    not independent samples, which is what the frame-pooled regression assumes.
    """
    g = np.repeat(np.arange(trials), frames)
    x = np.repeat(rng.normal(0.0, 1.0, trials), frames) + rng.normal(0.0, 0.1, g.size)
    y = 1.0 + slope * x + np.repeat(rng.normal(0.0, trial_sd, trials), frames) + rng.normal(0.0, 0.3, g.size)
    return x, y, g


def test_an_tstats_p_formatting_names_underflow() -> None:
    assert format_p(0.0) == "P < 1e-300"
    assert format_p(1e-310) == "P < 1e-300"
    assert format_p(3.2e-48) == "P = 3.20e-48"
    assert format_p(0.0123) == "P = 0.012"
    assert format_p(math.nan) == "P = n/a"


@pytest.mark.parametrize(("k", "n"), [(0, 5), (3, 5), (5, 5), (17, 40)])
def test_an_tstats_success_intervals_match_statsmodels(k: int, n: int) -> None:
    from statsmodels.stats.proportion import proportion_confint

    w = proportion(k, n)
    lo, hi = proportion_confint(k, n, alpha=0.05, method="wilson")
    assert (w.low, w.high) == pytest.approx((lo, hi), abs=1e-9)
    e = proportion(k, n, method="exact")
    lo, hi = proportion_confint(k, n, alpha=0.05, method="beta")
    assert (e.low, e.high) == pytest.approx((lo, hi), abs=1e-9)
    assert w.low <= k / n <= w.high and (w.high > w.low)  # a 0 % or 100 % rate still has a width


def test_an_tstats_holm_matches_statsmodels() -> None:
    from statsmodels.stats.multitest import multipletests

    p = [0.01, 0.04, 0.03, 0.2, 0.001]
    assert holm(p) == pytest.approx(list(multipletests(p, method="holm")[1]))


def test_an_tstats_comparison_picks_the_test_its_assumptions_allow() -> None:
    from statsmodels.stats.oneway import anova_oneway

    rng = np.random.default_rng(1)
    normal = {"P": rng.normal(10, 1, 8), "P+HC": rng.normal(12, 1, 8), "P+BC(A)": rng.normal(10.5, 1, 8)}
    c = compare_values("max_torque", "case i", {k: list(v) for k, v in normal.items()})
    assert c.test == "one-way ANOVA" and "Levene" in c.assumptions
    assert c.p == pytest.approx(sps.f_oneway(*normal.values()).pvalue)
    assert c.p < 0.01 and len(c.pairwise) == 3
    # unequal spread: Welch's ANOVA, as statsmodels computes it
    spread = {"a": rng.normal(0, 0.2, 10), "b": rng.normal(0.5, 3.0, 10), "c": rng.normal(0.1, 0.2, 10)}
    c = compare_values("energy", "case ii", {k: list(v) for k, v in spread.items()})
    assert c.test == "Welch's ANOVA"
    ref = anova_oneway(list(spread.values()), use_var="unequal")
    assert c.statistic == pytest.approx(ref.statistic) and c.p == pytest.approx(ref.pvalue)
    # heavy-tailed values, or groups too small to check: Kruskal-Wallis
    skew = {"a": list(rng.exponential(1, 12) ** 3), "b": list(rng.exponential(1, 12) ** 3 + 2)}
    c = compare_values("propulsion", "case iii", skew)
    assert c.test == "Kruskal-Wallis H" and c.p == pytest.approx(sps.kruskal(*skew.values()).pvalue)
    c = compare_values("clearance", "case iv", {"a": [1.0, 2.0], "b": [3.0, 4.0]})
    assert c.test == "Kruskal-Wallis H" and "not testable" in c.assumptions


def test_an_tstats_success_comparison() -> None:
    c = compare_success("case i", {"P": (1, 10), "P+HC": (9, 10)})
    assert c.test == "Fisher's exact" and c.p == pytest.approx(sps.fisher_exact([[1, 9], [9, 1]]).pvalue)
    c = compare_success("case i", {"P": (1, 5), "P+HC": (4, 5), "P+BC(A)": (5, 5)})
    assert c.test == "chi-square test of independence" and "doubtful" in c.assumptions


def test_an_tstats_mixed_model_p_is_the_trial_level_p() -> None:
    """Balanced design with x set per trial: the mixed model's slope and SE are those of OLS on the trial means.

    So its Wald z test has an exact reference, the regression of the 12 trial means, whatever the frame count.
    """
    rng = np.random.default_rng(7)
    trials, frames = 12, 80
    g = np.repeat(np.arange(trials), frames)
    xt = rng.normal(0, 1, trials)
    x = xt[g]
    y = 1.0 + 0.4 * x + rng.normal(0, 1.0, trials)[g] + rng.normal(0, 0.3, g.size)
    mixed = mixed_fit(x, y, g)
    means = np.array([y[g == t].mean() for t in range(trials)])
    ref = sps.linregress(xt, means)
    assert mixed.slope == pytest.approx(ref.slope, rel=1e-6)
    assert mixed.stderr == pytest.approx(ref.stderr, rel=1e-2)  # REML optimiser tolerance
    assert mixed.p == pytest.approx(2 * sps.norm.sf(abs(ref.slope / ref.stderr)), rel=1e-2)
    assert mixed.groups == trials and mixed.n == trials * frames
    pooled = pooled_fit(x, y, g)
    assert pooled.slope == pytest.approx(ref.slope, rel=1e-9)  # same slope, ...
    assert pooled.stderr < mixed.stderr / 4  # ... but it believes it has 960 independent samples


def test_an_tstats_frame_pooled_p_is_anticonservative_trial_level_is_not() -> None:
    """Under no effect (slope 0) with a trial-level random effect, count how often each method says P < 0.05."""
    rng = np.random.default_rng(2026)
    reps = 200
    pooled_hits = cluster_hits = 0
    mixed_hits, mixed_reps = 0, 40
    for r in range(reps):
        x, y, g = campaign(rng, slope=0.0)
        pooled_hits += pooled_fit(x, y, g).p < 0.05
        cluster_hits += cluster_fit(x, y, g).p < 0.05
        if r < mixed_reps:
            mixed_hits += mixed_fit(x, y, g).p < 0.05
    pooled_rate, cluster_rate, mixed_rate = pooled_hits / reps, cluster_hits / reps, mixed_hits / mixed_reps
    # nominal 5 %: the pooled form rejects a true null most of the time
    assert pooled_rate > 0.5, pooled_rate
    # binomial(200, 0.05) stays below 0.11 with probability > 0.999; z tests on 12 trials run a little hot
    assert cluster_rate < 0.11, cluster_rate
    assert mixed_rate <= 0.2, mixed_rate
    # and a real effect is found at the trial level
    x, y, g = campaign(rng, slope=1.0)
    f = mixed_fit(x, y, g)
    assert f.p < 0.01 and abs(f.slope - 1.0) < 4 * f.stderr
    c = cluster_fit(x, y, g)
    assert c.p < 0.01 and c.dof == 11
