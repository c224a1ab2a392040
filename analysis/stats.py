"""Significance tests between two safety filters, per forecast setting, as in the paper.

For every setting and metric the two one-sided hypotheses "A is better than B" and "B is
better than A" are tested. The tested metrics (:data:`TESTED_METRICS`), their test and the
direction of "better" (lower for collision, disconnection, IPM and d_min(T), higher for
lambda2_min) come from the metric registry :data:`safeswarm.evaluation.metrics.METRICS`. The
significance mark goes to the filter whose one-sided p-value is below ``alpha``; at
``alpha < 0.5`` at most one of the two can be, since the two p-values of a test sum to one.

Rates (collision, disconnection): the two-sample z test of proportions with the pooled
proportion (:func:`statsmodels.stats.proportion.proportions_ztest`),

    z = (p_a - p_b) / sqrt(p (1 - p) (1/n_a + 1/n_b)),   p = (k_a + k_b) / (n_a + n_b),

with p_a = k_a / n_a; "A lower" has p-value Phi(z), "A higher" 1 - Phi(z). When both rates
are 0 or both are 1 the pooled variance is zero and z is undefined: the p-values are NaN
and the ``note`` says so.

Means (IPM, lambda2_min, d_min): Welch's unequal-variance t test
(:func:`scipy.stats.ttest_ind` with ``equal_var=False``),

    t = (m_a - m_b) / sqrt(s_a^2/n_a + s_b^2/n_b),
    nu = (s_a^2/n_a + s_b^2/n_b)^2 / ((s_a^2/n_a)^2/(n_a - 1) + (s_b^2/n_b)^2/(n_b - 1)),

with sample variances s^2 (ddof=1); "A lower" has p-value F_nu(t), "A higher" 1 - F_nu(t)
(Student t distribution with nu degrees of freedom). With zero variance in both samples
(t and nu are 0/0 or x/0), or fewer than two values in a sample, the p-values are NaN and
the ``note`` says so.

Intervals: the Wilson score interval of a proportion k / n at level 1 - alpha
(:func:`wilson_interval`; :func:`cell_interval` at alpha = 0.05 for a rate of Table I),

    (p + z^2/(2n) -+ z sqrt(p (1 - p)/n + z^2/(4n^2))) / (1 + z^2/n),   z = Phi^-1(1 - alpha/2),

and for a mean of Table I m +- t(0.975, n - 1) SEM (:func:`cell_interval`).

Failed runs (non-empty ``error``) and missing values are left out of every test.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
import pandas as pd
from scipy import stats as sps
from statsmodels.stats.proportion import proportion_confint, proportions_ztest

from safeswarm.errors import SafeswarmError
from safeswarm.evaluation.metrics import Metric
from safeswarm.experiment.results_summary import SUMMARY_METRICS, ok_runs

__all__ = [
    "STATS_COLUMNS",
    "TESTED_METRICS",
    "AnalysisError",
    "Comparison",
    "cell_interval",
    "compare_filters",
    "ok_runs",
    "proportion_test",
    "significance_marks",
    "welch_test",
    "wilson_interval",
]


class AnalysisError(SafeswarmError, ValueError):
    """A run directory or a request that cannot be analysed (the message says why)."""


#: The tested metrics (registry entries with a test), in the order of the paper's Table I.
TESTED_METRICS: MappingProxyType[str, Metric] = MappingProxyType(
    {m.column: m for m in SUMMARY_METRICS if m.test is not None}
)

#: Columns of :func:`compare_filters`.
STATS_COLUMNS: tuple[str, ...] = (
    "setting",
    "metric",
    "test",
    "filter_a",
    "filter_b",
    "n_a",
    "n_b",
    "value_a",
    "value_b",
    "unit",
    "statistic",
    "df",
    "p_a_better",
    "p_b_better",
    "alpha",
    "better",
    "note",
)


@dataclass(frozen=True)
class Comparison:
    """Outcome of one two-sample test of "A better than B" and "B better than A".

    ``statistic`` is z or t of A minus B; ``df`` the Welch degrees of freedom (NaN for the z
    test); ``note`` is empty unless the test is undefined or data were dropped.
    """

    n_a: int
    n_b: int
    value_a: float
    value_b: float
    statistic: float
    df: float
    p_a_better: float
    p_b_better: float
    note: str = ""


def proportion_test(
    count_a: int, n_a: int, count_b: int, n_b: int, *, lower_is_better: bool = True
) -> Comparison:
    """One-sided pooled two-sample z tests of proportions, both directions.

    z = (p_a - p_b) / sqrt(p (1 - p) (1/n_a + 1/n_b)) with p_a = k_a/n_a, p_b = k_b/n_b and
    the pooled p = (k_a + k_b)/(n_a + n_b); computed by
    :func:`statsmodels.stats.proportion.proportions_ztest` with ``alternative="smaller"``
    (p-value Phi(z)) and ``"larger"`` (1 - Phi(z)).

    Parameters
    ----------
    count_a, n_a, count_b, n_b : int
        Events and trials of A and B.
    lower_is_better : bool
        True when a lower rate is better (collisions, disconnections).

    Returns
    -------
    Comparison
        ``value_*`` are the rates; p-values NaN (with a note) when a sample is empty or
        the pooled proportion is 0 or 1.
    """
    for name, k, n in (("a", count_a, n_a), ("b", count_b, n_b)):
        if n < 0 or not 0 <= k <= max(n, 0):
            raise ValueError(f"sample {name}: need 0 <= count <= n, got count={k}, n={n}")
    rate_a = count_a / n_a if n_a else math.nan
    rate_b = count_b / n_b if n_b else math.nan
    nan = math.nan
    if n_a == 0 or n_b == 0:
        return Comparison(n_a, n_b, rate_a, rate_b, nan, nan, nan, nan, "no runs in a sample")
    pooled = (count_a + count_b) / (n_a + n_b)
    if pooled in (0.0, 1.0):
        note = f"both proportions {int(pooled)}: z undefined"
        return Comparison(n_a, n_b, rate_a, rate_b, nan, nan, nan, nan, note)
    counts, nobs = np.array([count_a, count_b]), np.array([n_a, n_b])
    z, p_smaller = proportions_ztest(counts, nobs, alternative="smaller")
    _, p_larger = proportions_ztest(counts, nobs, alternative="larger")
    p_a, p_b = (p_smaller, p_larger) if lower_is_better else (p_larger, p_smaller)
    return Comparison(n_a, n_b, rate_a, rate_b, float(z), nan, float(p_a), float(p_b))


def wilson_interval(count: int, n: int, alpha: float = 0.05) -> tuple[float, float]:
    """Wilson score interval of a proportion k / n at level 1 - alpha, holding k / n.

    [lo, hi] = (p + z^2/(2n) -+ z sqrt(p (1 - p)/n + z^2/(4n^2))) / (1 + z^2/n) with
    p = k / n and z = Phi^-1(1 - alpha/2), from
    :func:`statsmodels.stats.proportion.proportion_confint` (``method="wilson"``), then
    clamped to lo <= p <= hi (at k = 0 or n rounding can leave p just outside).

    Raises
    ------
    ValueError
        n < 1 or k not in 0..n.
    """
    if n < 1 or not 0 <= count <= n:
        raise ValueError(f"wilson_interval: need n >= 1 and 0 <= count <= n, got {count}, {n}")
    lo, hi = proportion_confint(count, n, alpha=alpha, method="wilson")
    return min(float(lo), count / n), max(float(hi), count / n)


def welch_test(
    x_a: Sequence[float] | np.ndarray,
    x_b: Sequence[float] | np.ndarray,
    *,
    lower_is_better: bool = True,
) -> Comparison:
    """One-sided Welch t tests (unequal variances), both directions.

    t = (m_a - m_b) / sqrt(s_a^2/n_a + s_b^2/n_b) with Welch–Satterthwaite degrees of
    freedom nu = (s_a^2/n_a + s_b^2/n_b)^2 / ((s_a^2/n_a)^2/(n_a-1) + (s_b^2/n_b)^2/(n_b-1));
    computed by :func:`scipy.stats.ttest_ind` (``equal_var=False``) with
    ``alternative="less"`` (p-value F_nu(t)) and ``"greater"`` (1 - F_nu(t)).

    Parameters
    ----------
    x_a, x_b : array_like of float
        Samples of A and B; NaN values are dropped (and counted in the note).
    lower_is_better : bool
        True when a lower mean is better.

    Returns
    -------
    Comparison
        ``value_*`` are the sample means; p-values NaN (with a note) when a sample has
        fewer than two values or both samples have zero variance.
    """
    a, b = np.asarray(x_a, dtype=float), np.asarray(x_b, dtype=float)
    dropped = int(np.isnan(a).sum() + np.isnan(b).sum())
    a, b = a[~np.isnan(a)], b[~np.isnan(b)]
    notes = [f"{dropped} missing values dropped"] if dropped else []
    mean_a = float(a.mean()) if a.size else math.nan
    mean_b = float(b.mean()) if b.size else math.nan
    nan = math.nan

    def undefined(why: str) -> Comparison:
        return Comparison(
            a.size, b.size, mean_a, mean_b, nan, nan, nan, nan, "; ".join([*notes, why])
        )

    if a.size < 2 or b.size < 2:
        return undefined("fewer than 2 values in a sample: Welch t undefined")
    if np.ptp(a) == 0 and np.ptp(b) == 0:
        return undefined("zero variance in both samples: Welch t undefined")
    with warnings.catch_warnings():
        # scipy warns about cancellation for a constant sample; its variance is exactly 0.
        warnings.filterwarnings("ignore", "Precision loss occurred", RuntimeWarning)
        less = sps.ttest_ind(a, b, equal_var=False, alternative="less")
        greater = sps.ttest_ind(a, b, equal_var=False, alternative="greater")
    p_a, p_b = (less.pvalue, greater.pvalue) if lower_is_better else (greater.pvalue, less.pvalue)
    return Comparison(
        a.size,
        b.size,
        mean_a,
        mean_b,
        float(less.statistic),
        float(less.df),
        float(p_a),
        float(p_b),
        "; ".join(notes),
    )


def _check_filters(results: pd.DataFrame, names: Sequence[str]) -> None:
    known = list(dict.fromkeys(results["filter"].astype(str)))
    for name in names:
        if name not in known:
            raise AnalysisError(f"unknown filter {name!r}; the run has: {', '.join(known)}")


def compare_filters(
    results: pd.DataFrame,
    filter_a: str = "lisic",
    filter_b: str = "reactive",
    *,
    alpha: float = 0.05,
    metrics: Sequence[str] | None = None,
    settings: Sequence[str] | None = None,
) -> pd.DataFrame:
    """Test filter A against filter B in every setting and metric (see the module doc).

    Parameters
    ----------
    results : pandas.DataFrame
        Rows of a study (``results.parquet``); failed runs are left out.
    filter_a, filter_b : str
        Filter keys (default: LISIC against RC, as the paper).
    alpha : float
        Significance level of each one-sided test.
    metrics : sequence of str, optional
        Keys of :data:`TESTED_METRICS` (default: all); metrics missing from ``results`` are
        skipped.
    settings : sequence of str, optional
        Settings to test (default: all in ``results``, in order of appearance).

    Returns
    -------
    pandas.DataFrame
        One row per (setting, metric), columns :data:`STATS_COLUMNS`: ``value_a`` and
        ``value_b`` are rates (fractions) or means in the stored unit named by ``unit``
        (SI, as the results); ``better`` is "a", "b" or "" (no significant difference, or
        test undefined).

    Raises
    ------
    AnalysisError
        A filter is not in ``results``, A equals B, an unknown metric, or a bad alpha.
    """
    if filter_a == filter_b:
        raise AnalysisError(f"compare two different filters, got {filter_a!r} twice")
    if not 0 < alpha < 0.5:
        raise AnalysisError(f"alpha must be in (0, 0.5), got {alpha!r}")
    _check_filters(results, [filter_a, filter_b])
    names = list(TESTED_METRICS) if metrics is None else list(metrics)
    unknown = [m for m in names if m not in TESTED_METRICS]
    if unknown:
        raise AnalysisError(f"unknown metrics {unknown}; known: {list(TESTED_METRICS)}")
    ok = ok_runs(results)
    if settings is None:
        settings = list(dict.fromkeys(results["setting"].astype(str)))
    rows = []
    for setting in settings:
        here = ok[ok["setting"] == setting]
        sample_a, sample_b = here[here["filter"] == filter_a], here[here["filter"] == filter_b]
        for name in names:
            info = TESTED_METRICS[name]
            if info.column not in results:
                continue
            if info.test == "z":
                xa = sample_a[info.column].dropna().astype(bool)
                xb = sample_b[info.column].dropna().astype(bool)
                res = proportion_test(
                    int(xa.sum()), len(xa), int(xb.sum()), len(xb),
                    lower_is_better=info.lower_is_better,
                )  # fmt: skip
            else:
                res = welch_test(
                    sample_a[info.column].astype(float).to_numpy(),
                    sample_b[info.column].astype(float).to_numpy(),
                    lower_is_better=info.lower_is_better,
                )
            better = "a" if res.p_a_better < alpha else "b" if res.p_b_better < alpha else ""
            rows.append(
                {
                    "setting": setting,
                    "metric": name,
                    "test": info.test,
                    "filter_a": filter_a,
                    "filter_b": filter_b,
                    "n_a": res.n_a,
                    "n_b": res.n_b,
                    "value_a": res.value_a,
                    "value_b": res.value_b,
                    "unit": "fraction" if info.kind == "indicator" else info.unit,
                    "statistic": res.statistic,
                    "df": res.df,
                    "p_a_better": res.p_a_better,
                    "p_b_better": res.p_b_better,
                    "alpha": alpha,
                    "better": better,
                    "note": res.note,
                }
            )
    return pd.DataFrame(rows, columns=list(STATS_COLUMNS))


def significance_marks(stats: pd.DataFrame | None) -> frozenset[tuple[str, str, str]]:
    """(setting, filter, metric) of every significantly better filter in ``stats``.

    Parameters
    ----------
    stats : pandas.DataFrame or None
        Output of :func:`compare_filters` (None: no marks).
    """
    if stats is None or stats.empty:
        return frozenset()
    marks = set()
    for row in stats.itertuples(index=False):
        if row.better == "a":
            marks.add((row.setting, row.filter_a, row.metric))
        elif row.better == "b":
            marks.add((row.setting, row.filter_b, row.metric))
    return frozenset(marks)


def cell_interval(row: pd.Series, metric: Metric) -> tuple[float, float]:
    """95 % CI of a summary cell: Wilson interval for rates, mean ± t_{0.975, n-1} SEM for means.

    A cell is a row of :func:`~safeswarm.experiment.results_summary.summary`; NaN where undefined
    (no runs, or n < 2 for a mean).
    """
    n = int(row["n_missions"])
    value = float(row[metric.summary_column])
    if n == 0 or math.isnan(value):
        return math.nan, math.nan
    if metric.kind == "indicator":
        k = round(value * n)
        low, high = proportion_confint(k, n, alpha=0.05, method="wilson")
        # the Wilson bounds at k = 0 and k = n are 0 and 1 exactly; statsmodels returns
        # them with rounding error (2e-19 at k = 0), which would put a published 0 % outside
        return (0.0 if k == 0 else float(low)), (1.0 if k == n else float(high))
    sem = float(row[metric.sem_column])
    if n < 2 or math.isnan(sem):
        return math.nan, math.nan
    half = float(sps.t.ppf(0.975, n - 1)) * sem
    return value - half, value + half
