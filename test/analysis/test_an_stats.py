"""S3.3 statistics: suspended sections, maximum torque pairs, slopes moving vs stuck, against scipy."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sps

from snake_analysis.stats import (
    FrameStats,
    StatsError,
    anova,
    ideal_torque,
    longest_section,
    regression,
    summarize,
)
from snake_analysis.synth import demo_trial, write_trial
from snake_analysis.trial import load_trial


def test_an_stats_regression_recovers_a_known_slope_like_scipy() -> None:
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 8, 400)
    y = 1.7 * x - 0.4 + rng.normal(0, 0.3, x.size)
    x[::50] = np.nan  # frames that do not qualify are dropped
    r = regression(x, y)
    ok = np.isfinite(x)
    ref = sps.linregress(x[ok], y[ok])
    assert r.slope == pytest.approx(ref.slope) and r.intercept == pytest.approx(ref.intercept)
    assert r.r2 == pytest.approx(ref.rvalue**2) and r.p == pytest.approx(ref.pvalue)
    assert r.dof == ok.sum() - 2 and r.n == ok.sum()
    assert r.slope == pytest.approx(1.7, abs=0.05)


def test_an_stats_anova_separates_known_group_means_like_scipy() -> None:
    rng = np.random.default_rng(2)
    moving = rng.normal(-0.5, 0.1, 300)
    stuck = rng.normal(-0.2, 0.1, 200)
    a = anova(moving, stuck)
    ref = sps.f_oneway(moving, stuck)
    assert a.f == pytest.approx(ref.statistic) and a.p == pytest.approx(ref.pvalue)
    assert (a.dof_between, a.dof_within) == (1, 498)
    assert a.means == pytest.approx((moving.mean(), stuck.mean()))
    assert a.means[0] == pytest.approx(-0.5, abs=0.03)
    same = anova(rng.normal(0, 1, 300), rng.normal(0, 1, 300))
    assert same.p > 1e-3


def test_an_stats_too_little_data_raises() -> None:
    with pytest.raises(StatsError):
        regression(np.array([1.0, 2.0]), np.array([1.0, 2.0]))
    with pytest.raises(StatsError):
        anova(np.array([1.0]), np.array([1.0, 2.0]))


def test_an_stats_longest_section_by_inner_wheels() -> None:
    fz = np.arange(1.0, 11.0)[None, :].repeat(4, axis=0)
    inner = np.zeros((4, 10), dtype=bool)
    inner[0, [2, 3, 4]] = True  # wheels 3-5 inner: section wheel 2 .. wheel 6, 4 links
    inner[0, [7]] = True  # a shorter one: wheel 7 .. wheel 9
    inner[1, [0, 1, 2]] = True  # runs from the head: no end wheel in front, not a section
    inner[2, [8, 9]] = True  # runs to the tail: not a section
    inner[3, [1, 3]] = True  # two sections of 2 links: the most anterior wins
    links, ends = longest_section(inner, fz)
    assert links[0] == 4 and ends[0] == fz[0, 1] + fz[0, 5]
    assert np.isnan(links[1]) and np.isnan(links[2])
    assert links[3] == 2 and ends[3] == fz[3, 0] + fz[3, 2]


def test_an_stats_longest_section_on_every_pattern_of_ten_wheels() -> None:
    """All 1024 patterns against the definition, one frame at a time: ends not inner, all between inner."""
    rows = ((np.arange(1024)[:, None] >> np.arange(10)) & 1).astype(bool)
    fz = np.random.default_rng(1).normal(size=(1024, 10))
    links, ends = longest_section(rows, fz)
    for r, row in enumerate(rows):
        sections = [
            (b - a, -a)
            for a in range(10)
            for b in range(a + 2, 10)
            if not row[a] and not row[b] and row[a + 1 : b].all()
        ]
        if not sections:
            assert np.isnan(links[r]) and np.isnan(ends[r])
            continue
        span, minus_a = max(sections)  # the longest, then the most anterior
        assert links[r] == span and ends[r] == fz[r, -minus_a] + fz[r, -minus_a + span]


def test_an_stats_ideal_relation_slope_and_intercept() -> None:
    # S3.3: slope n_f n_b/(n_f+n_b) L against F_r,z,1, intercept -(n_f+n_b)/2 w L
    for n_f, n_b in [(1, 1), (3, 2), (4, 5)]:
        length, weight = 0.1, 2.45
        tau = ideal_torque(np.array([0.0, 2.0]), n_f, n_b, length, weight)
        assert tau[0] == pytest.approx(-(n_f + n_b) / 2 * weight * length)
        assert (tau[1] - tau[0]) / 2.0 == pytest.approx(n_f * n_b / (n_f + n_b) * length)


def test_an_stats_frames_of_a_trial(tmp_path: Path) -> None:
    spec = demo_trial(seed=3, duration=3.0)
    a = load_trial(write_trial(tmp_path, spec))
    st = a.stats
    n = a.frames.n
    assert st.max_torque.shape == (n,)
    # the max torque is the largest of joints 1..9 each frame
    tau = 1.78 * a.frames.current[:, :9]
    np.testing.assert_allclose(st.max_torque, tau.max(axis=1))
    # criterion 1 sections are bounded by touching wheels, and their length is an integer >= 2
    ok = np.isfinite(st.suspended_links_force)
    assert ok.any() and (st.suspended_links_force[ok] >= 2).all()
    # moving for the first part (10 mm/s), stuck after
    assert st.moving[: n // 4].all() and not st.moving[-n // 5 :].any()
    # slopes come from the surfaces in contact: within the tent's faces
    finite = st.slope_steepest[np.isfinite(st.slope_steepest)]
    assert finite.size and (finite >= -np.arctan(0.12 / 0.245) - 1e-6).all()
    summary = summarize(FrameStats.concat([st, st]))
    assert summary.suspended_force is not None and summary.suspended_force.n == 2 * ok.sum()
    assert summary.slope_max_force is not None
