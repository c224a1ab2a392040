"""Paired tests of two filters flown on the same missions.

Candidate and baseline of a study fly the same missions on the same truth, so their rows pair
by mission; the tests here use the pairs (the unpaired z and Welch tests of
:mod:`~safeswarm.analysis.stats` are the paper's and stay for its Table I).

Rates (indicator metrics: collision, disconnection). With b missions where only the candidate
has the event, c where only the baseline has it and n pairs, the paired difference of the
rates is D = (b - c) / n.

- :func:`newcombe_interval`: Newcombe's (1998) method 10 interval for D, from the Wilson
  intervals (l_k, u_k) of the two marginal rates p_1 (candidate), p_2 (baseline) and the
  correlation phi of the 2 x 2 table (its numerator r u - s t reduced to 0 or by n/2 as
  Newcombe's continuity correction prescribes):

      L = D - sqrt((p_1 - l_1)^2 - 2 phi (p_1 - l_1)(u_2 - p_2) + (u_2 - p_2)^2)
      U = D + sqrt((p_2 - l_2)^2 - 2 phi (p_2 - l_2)(u_1 - p_1) + (u_1 - p_1)^2)

  (statsmodels 0.15 has no paired interval; its Wilson interval is used.)
- superiority (D < 0): the exact McNemar test, one-sided: p = P(X <= b), X ~ Bin(b + c, 1/2)
  (:func:`scipy.stats.binomtest`);
- non-inferiority (D < margin): the p-value of the interval, p = the least alpha at which the
  one-sided upper bound U(alpha) (the method-10 bound with z = Phi^-1(1 - alpha)) falls below
  the margin, so that p < alpha exactly when U(alpha) < margin.

Means (d_min(T), lambda2_min, the fraction reaching the target, IPM): with the paired
differences d_i = x_cand,i - x_base,i,

- the one-sided paired t test of mean(d) against 0 (superiority) or the margin
  (non-inferiority) (:func:`scipy.stats.ttest_1samp` on d - margin), the verdict's test;
- the Wilcoxon signed-rank test of the same shift (:func:`scipy.stats.wilcoxon`), reported;
- a percentile bootstrap interval of mean(d) (:func:`scipy.stats.bootstrap`, 9999 resamples,
  seeded), reported.

Directions: "lower is better" tests D < 0 or D < margin; "higher is better" flips the sign of
D first (so a claim always reads "the candidate is better, or worse by less than the margin").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize
from scipy import stats as sps
from statsmodels.stats.proportion import proportion_confint

from safeswarm.analysis.stats import AnalysisError

__all__ = [
    "PairedResult",
    "mcnemar_superiority",
    "newcombe_interval",
    "paired_means",
    "paired_rates",
    "rate_non_inferiority",
]

#: Bootstrap resamples of a mean paired difference, and the seed of their generator.
BOOTSTRAP_RESAMPLES = 9999
BOOTSTRAP_SEED = 20261225


@dataclass(frozen=True)
class PairedResult:
    """A paired comparison on n missions, in the metric's unit, "better" made "lower".

    ``difference`` is D = candidate - baseline (sign turned for a higher-is-better metric);
    ``low``, ``high`` its two-sided interval at 1 - 2 alpha (the one-sided test's bound is
    ``high``); ``p`` the one-sided p-value of the claim; ``secondary_p`` the Wilcoxon
    signed-rank p-value for means (NaN for rates); ``note`` why a value is missing.
    """

    n: int
    candidate: float
    baseline: float
    difference: float
    low: float
    high: float
    p: float
    secondary_p: float = math.nan
    discordant: tuple[int, int] | None = None
    note: str = ""


def _table(candidate: np.ndarray, baseline: np.ndarray) -> tuple[int, int, int, int]:
    """(r, s, t, u): both, candidate only, baseline only, neither, of two 0/1 arrays."""
    a = np.asarray(candidate, dtype=bool)
    b = np.asarray(baseline, dtype=bool)
    if a.shape != b.shape or a.ndim != 1:
        raise AnalysisError(f"paired rates: two 1-d arrays of one length, got {a.shape}, {b.shape}")
    return int(np.sum(a & b)), int(np.sum(a & ~b)), int(np.sum(~a & b)), int(np.sum(~a & ~b))


def newcombe_interval(
    r: int, s: int, t: int, u: int, alpha: float = 0.05, *, one_sided: bool = False
) -> tuple[float, float]:
    """Newcombe's method-10 interval (module doc) of D = p_1 - p_2 = (s - t) / n.

    ``r`` pairs where both have the event, ``s`` only the first, ``t`` only the second, ``u``
    neither. Two-sided at 1 - alpha, or with ``one_sided`` the bounds of the one-sided
    1 - alpha intervals (z = Phi^-1(1 - alpha)).
    """
    n = r + s + t + u
    if n < 1:
        raise AnalysisError("newcombe_interval: no pairs")
    level = 2 * alpha if one_sided else alpha
    p1, p2 = (r + s) / n, (r + t) / n
    l1, u1 = proportion_confint(r + s, n, alpha=level, method="wilson")
    l2, u2 = proportion_confint(r + t, n, alpha=level, method="wilson")
    product = (r + s) * (t + u) * (r + t) * (s + u)
    phi = 0.0
    if product > 0:
        numerator = r * u - s * t
        corrected = numerator - n / 2 if numerator > n / 2 else (numerator if numerator < 0 else 0)
        phi = corrected / math.sqrt(product)
    d = p1 - p2
    low = d - math.sqrt(max((p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2, 0))
    high = d + math.sqrt(max((p2 - l2) ** 2 - 2 * phi * (p2 - l2) * (u1 - p1) + (u1 - p1) ** 2, 0))
    return low, high


def mcnemar_superiority(s: int, t: int) -> float:
    """One-sided exact McNemar p-value that the first has the lower rate.

    ``s`` discordant pairs where only the first has the event, ``t`` where only the second
    does: P(X <= s) for X ~ Bin(s + t, 1/2); 1 without discordant pairs.
    """
    if s + t == 0:
        return 1.0
    return float(sps.binomtest(s, s + t, 0.5, alternative="less").pvalue)


def rate_non_inferiority(r: int, s: int, t: int, u: int, margin: float) -> float:
    """The p-value of "D < margin" from the one-sided Newcombe bound (module doc).

    The least alpha in (1e-12, 0.5] with U(alpha) < margin; 1 where even alpha = 0.5 (the
    point estimate) does not fall below the margin.
    """
    if not margin > 0:
        raise AnalysisError(f"rate_non_inferiority: margin must be > 0, got {margin!r}")

    def excess(alpha: float) -> float:
        return newcombe_interval(r, s, t, u, alpha, one_sided=True)[1] - margin

    if excess(0.5) >= 0:
        return 1.0
    if excess(1e-12) < 0:
        return 1e-12
    return float(optimize.brentq(excess, 1e-12, 0.5, xtol=1e-14, rtol=1e-10))


def paired_rates(
    candidate: np.ndarray, baseline: np.ndarray, margin: float = 0.0, alpha: float = 0.05
) -> PairedResult:
    """Paired comparison of two 0/1 outcomes (lower is better); superiority if margin is 0."""
    r, s, t, u = _table(candidate, baseline)
    n = r + s + t + u
    if n < 1:
        raise AnalysisError("paired rates: no pairs")
    low, high = newcombe_interval(r, s, t, u, alpha, one_sided=True)
    p = mcnemar_superiority(s, t) if margin == 0 else rate_non_inferiority(r, s, t, u, margin)
    return PairedResult(n, (r + s) / n, (r + t) / n, (s - t) / n, low, high, p,
                        discordant=(s, t))  # fmt: skip


def paired_means(
    candidate: np.ndarray, baseline: np.ndarray, margin: float = 0.0, alpha: float = 0.05
) -> PairedResult:
    """Paired comparison of two samples (lower is better): t test, Wilcoxon, bootstrap."""
    a = np.asarray(candidate, dtype=float)
    b = np.asarray(baseline, dtype=float)
    if a.shape != b.shape or a.ndim != 1:
        raise AnalysisError(f"paired means: two 1-d arrays of one length, got {a.shape}, {b.shape}")
    keep = np.isfinite(a) & np.isfinite(b)
    a, b = a[keep], b[keep]
    n = a.size
    if n < 2:
        raise AnalysisError(f"paired means: need 2 finite pairs, got {n}")
    d = a - b
    mean = float(d.mean())
    if np.all(d == d[0]):  # no spread: no t statistic, no resampling
        p = 0.0 if mean < margin else 1.0
        return PairedResult(n, float(a.mean()), float(b.mean()), mean, mean, mean, p,
                            note="all paired differences equal")  # fmt: skip
    p = float(sps.ttest_1samp(d - margin, 0.0, alternative="less").pvalue)
    shifted = d - margin
    secondary = (
        float(sps.wilcoxon(shifted, alternative="less").pvalue) if np.any(shifted != 0) else 1.0
    )
    boot = sps.bootstrap((d,), np.mean, n_resamples=BOOTSTRAP_RESAMPLES,
                         confidence_level=1 - 2 * alpha, method="percentile",
                         random_state=np.random.default_rng(BOOTSTRAP_SEED))  # fmt: skip
    interval = boot.confidence_interval
    return PairedResult(n, float(a.mean()), float(b.mean()), mean, float(interval.low),
                        float(interval.high), p, secondary)  # fmt: skip
