"""Paired tests of two filters on the same missions (safeswarm.analysis.paired), checked
against scipy and statsmodels where they have the test, by simulation where they do not."""

import math

import numpy as np
import pytest
from scipy import stats as sps
from statsmodels.stats.contingency_tables import mcnemar

from safeswarm.analysis.paired import (
    mcnemar_superiority,
    newcombe_interval,
    paired_means,
    paired_rates,
    rate_non_inferiority,
)


@pytest.mark.parametrize(("s", "t"), [(0, 5), (5, 0), (3, 3), (18, 8), (1, 12), (40, 31)])
def test_one_sided_mcnemar_doubles_to_statsmodels_exact_two_sided(s, t):
    """2 min(P(X <= s), P(X >= s)) is statsmodels' exact McNemar p-value (capped at 1)."""
    lower, upper = mcnemar_superiority(s, t), mcnemar_superiority(t, s)
    two_sided = mcnemar([[10, s], [t, 10]], exact=True).pvalue
    assert min(1.0, 2 * min(lower, upper)) == pytest.approx(two_sided, rel=1e-12)


def _paired_draws(rng, n, p1, p2, rho, reps):
    """reps tables of n pairs of correlated Bernoulli(p1), Bernoulli(p2) (latent normals)."""
    z = rng.standard_normal((reps, n, 2))
    z[..., 1] = rho * z[..., 0] + math.sqrt(1 - rho**2) * z[..., 1]
    a = z[..., 0] < sps.norm.ppf(p1)
    b = z[..., 1] < sps.norm.ppf(p2)
    return a, b


def test_newcombe_interval_covers_the_paired_difference_at_its_level():
    """Monte Carlo: the 95 % interval covers the true D = p1 - p2 in 93-97 % of 2000 tables of
    200 correlated pairs (rates like the study's: 15 % and 12 %, latent correlation 0.8)."""
    rng = np.random.default_rng(3)
    a, b = _paired_draws(rng, 200, 0.15, 0.12, 0.8, 2000)
    covered = 0
    for x, y in zip(a, b, strict=True):
        r, s = int(np.sum(x & y)), int(np.sum(x & ~y))
        t, u = int(np.sum(~x & y)), int(np.sum(~x & ~y))
        low, high = newcombe_interval(r, s, t, u)
        covered += low <= 0.03 <= high
    assert 0.93 <= covered / 2000 <= 0.97


def test_newcombe_interval_approaches_the_wald_interval_on_many_pairs():
    """With many pairs the method-10 interval is D +- z sqrt((s + t)/n^2 - (s - t)^2/n^3)."""
    r, s, t, u = 30_000, 9_000, 6_000, 155_000
    n = r + s + t + u
    d = (s - t) / n
    half = sps.norm.ppf(0.975) * math.sqrt((s + t) / n**2 - (s - t) ** 2 / n**3)
    low, high = newcombe_interval(r, s, t, u)
    assert low == pytest.approx(d - half, abs=2e-4)
    assert high == pytest.approx(d + half, abs=2e-4)


@pytest.mark.parametrize("table", [(20, 18, 8, 554), (0, 3, 1, 196), (30, 0, 0, 170)])
def test_non_inferiority_p_is_the_level_where_the_bound_meets_the_margin(table):
    """p < alpha exactly when the one-sided upper bound at alpha lies below the margin."""
    margin = 0.03
    p = rate_non_inferiority(*table, margin)
    for alpha in (0.001, 0.01, 0.025, 0.05, 0.1, 0.2):
        high = newcombe_interval(*table, alpha, one_sided=True)[1]
        if abs(alpha - p) > 1e-9:
            assert (p < alpha) == (high < margin), (alpha, p, high)


def test_non_inferiority_holds_its_level_at_the_margin():
    """Monte Carlo: with the true D at the margin (15 % against 12 %, margin 3 points) the
    test rejects in at most alpha + 2 standard errors of 2000 simulated studies."""
    rng = np.random.default_rng(4)
    a, b = _paired_draws(rng, 300, 0.15, 0.12, 0.8, 2000)
    rejected = sum(paired_rates(x, y, margin=0.03).p < 0.05 for x, y in zip(a, b, strict=True))
    assert rejected / 2000 <= 0.05 + 2 * math.sqrt(0.05 * 0.95 / 2000)


def test_paired_rates_counts_and_superiority():
    cand = np.array([1, 0, 0, 0, 1, 0, 0, 0, 0, 0], bool)
    base = np.array([1, 1, 1, 1, 0, 1, 0, 0, 0, 0], bool)
    r = paired_rates(cand, base)
    assert (r.n, r.candidate, r.baseline, r.difference) == (10, 0.2, 0.5, -0.3)
    assert r.discordant == (1, 4)
    assert r.p == pytest.approx(sps.binom.cdf(1, 5, 0.5))
    assert r.low <= r.difference <= r.high


def test_paired_means_is_scipys_paired_t_and_wilcoxon():
    """The verdict's p is scipy's one-sided ttest_rel of candidate against baseline + margin,
    the secondary p its Wilcoxon signed-rank test; the bootstrap interval holds the mean."""
    rng = np.random.default_rng(5)
    base = rng.normal(6000.0, 3000.0, 150)
    cand = base + rng.normal(-400.0, 900.0, 150)
    for margin in (0.0, 500.0):
        r = paired_means(cand, base, margin=margin)
        assert r.p == pytest.approx(
            sps.ttest_rel(cand, base + margin, alternative="less").pvalue, rel=1e-10
        )
        d = cand - base - margin
        assert r.secondary_p == pytest.approx(sps.wilcoxon(d, alternative="less").pvalue)
        assert r.low < r.difference < r.high
    assert paired_means(cand, base) == paired_means(cand, base)  # seeded resampling


def test_paired_means_leaves_out_missing_pairs_and_needs_two():
    cand = np.array([1.0, np.nan, 3.0, 4.0])
    base = np.array([2.0, 1.0, np.inf, 5.0])
    assert paired_means(cand, base).n == 2
    with pytest.raises(ValueError, match="need 2 finite pairs"):
        paired_means(np.array([1.0, np.nan]), np.array([2.0, 3.0]))
