"""safeswarm.analysis.stats: z tests of proportions and Welch t tests against hand computations,
significance marks on the right filter, degenerate cases, failed runs left out."""

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from safeswarm.analysis.stats import (
    STATS_COLUMNS,
    TESTED_METRICS,
    AnalysisError,
    compare_filters,
    proportion_test,
    significance_marks,
    welch_test,
)
from safeswarm.experiment.rundir import normalise_results


def phi(z: float) -> float:
    """Standard normal cdf, by the error function."""
    return 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))


def frame(groups: dict[tuple[str, str], dict[str, list]], failed: int = 0) -> pd.DataFrame:
    """Results rows from {(setting, filter): {column: values}}; ``failed`` extra failed rows
    per group whose metrics would change every statistic if they were counted."""
    rows = []
    for (setting, name), cols in groups.items():
        n = len(next(iter(cols.values())))
        for i in range(n + failed):
            row = {"mission": i, "setting": setting, "filter": name}
            if i < n:
                row |= {k: v[i] for k, v in cols.items()} | {"error": "", "error_where": ""}
            else:
                row |= {"collision": True, "disconnection": True, "ipm": 1e6}
                row |= {"lambda2_min": -1e6, "dmin_target": 1e9}
                row |= {"error": "RuntimeError: boom", "error_where": "filter"}
            rows.append(row)
    return normalise_results(pd.DataFrame(rows))


# --- proportions ------------------------------------------------------------------------


def test_z_test_matches_the_pooled_formula_and_the_normal_cdf():
    k_a, n_a, k_b, n_b = 12, 100, 31, 120
    p_a, p_b = k_a / n_a, k_b / n_b
    pooled = (k_a + k_b) / (n_a + n_b)
    z = (p_a - p_b) / math.sqrt(pooled * (1 - pooled) * (1 / n_a + 1 / n_b))
    res = proportion_test(k_a, n_a, k_b, n_b)
    assert res.statistic == pytest.approx(z, rel=1e-12)
    assert res.p_a_better == pytest.approx(phi(z), rel=1e-9)  # A lower: P(Z <= z)
    assert res.p_b_better == pytest.approx(1 - phi(z), rel=1e-9)
    assert (res.value_a, res.value_b, res.n_a, res.n_b) == (p_a, p_b, n_a, n_b)
    assert math.isnan(res.df) and res.note == ""


def test_z_test_direction_flips_when_higher_is_better():
    low = proportion_test(5, 50, 15, 50, lower_is_better=True)
    high = proportion_test(5, 50, 15, 50, lower_is_better=False)
    assert high.p_a_better == low.p_b_better and high.p_b_better == low.p_a_better
    assert low.p_a_better < 0.05 < high.p_a_better


def test_z_test_reproduces_the_papers_disconnection_p_values():
    # Table I rates over 1000 missions: 9.9 % vs 44.8 % (HC-HC), 9.9 % vs 58 % (FC-HC).
    assert proportion_test(99, 1000, 448, 1000).p_a_better == pytest.approx(6.3e-69, rel=0.01)
    assert proportion_test(99, 1000, 580, 1000).p_a_better == pytest.approx(1.7e-114, rel=0.02)


@pytest.mark.parametrize(("k", "label"), [(0, "both proportions 0"), (10, "both proportions 1")])
def test_z_test_is_undefined_when_both_rates_are_0_or_1(k, label):
    res = proportion_test(k, 10, k, 10)
    assert math.isnan(res.statistic) and math.isnan(res.p_a_better) and math.isnan(res.p_b_better)
    assert label in res.note
    assert res.value_a == res.value_b == k / 10


def test_z_test_with_an_empty_sample_and_bad_counts():
    res = proportion_test(0, 0, 3, 10)
    assert math.isnan(res.p_a_better) and "no runs" in res.note
    with pytest.raises(ValueError, match="count"):
        proportion_test(11, 10, 0, 10)


# --- Welch ------------------------------------------------------------------------------


def welch_by_hand(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    t = (a.mean() - b.mean()) / math.sqrt(va + vb)
    nu = (va + vb) ** 2 / (va**2 / (a.size - 1) + vb**2 / (b.size - 1))
    return t, nu


def test_welch_matches_the_formula_and_welch_satterthwaite_df():
    a = [0.10, 0.02, 0.05, 0.00, 0.08, 0.04]
    b = [0.30, 0.12, 0.25, 0.41, 0.18, 0.22, 0.35, 0.15]
    t, nu = welch_by_hand(a, b)
    res = welch_test(a, b, lower_is_better=True)
    assert res.statistic == pytest.approx(t, rel=1e-12)
    assert res.df == pytest.approx(nu, rel=1e-12)
    assert res.p_a_better == pytest.approx(sps.t.sf(-t, nu), rel=1e-9)  # P(T <= t)
    assert res.p_b_better == pytest.approx(sps.t.sf(t, nu), rel=1e-9)
    assert res.value_a == pytest.approx(np.mean(a)) and res.value_b == pytest.approx(np.mean(b))
    assert res.p_a_better < 1e-3


def test_welch_higher_is_better_and_one_constant_sample():
    a = [6.0, 6.0, 6.0, 6.0]  # zero variance in one sample only: still defined
    b = [2.1, 2.6, 2.9, 2.3, 2.5]
    t, nu = welch_by_hand(a, b)
    res = welch_test(a, b, lower_is_better=False)
    assert res.statistic == pytest.approx(t) and res.df == pytest.approx(nu)
    assert res.p_a_better == pytest.approx(sps.t.sf(t, nu), rel=1e-9)
    assert res.p_a_better + res.p_b_better == pytest.approx(1.0)


def test_welch_is_undefined_for_zero_variance_in_both_or_tiny_samples():
    both = welch_test([1.0, 1.0, 1.0], [2.0, 2.0])
    assert math.isnan(both.statistic) and math.isnan(both.p_a_better)
    assert "zero variance in both" in both.note
    assert (both.value_a, both.value_b) == (1.0, 2.0)
    tiny = welch_test([1.0], [2.0, 3.0, 4.0])
    assert math.isnan(tiny.p_b_better) and "fewer than 2" in tiny.note


def test_welch_drops_missing_values_and_says_so():
    res = welch_test([1.0, np.nan, 2.0, 3.0], [4.0, 5.0, 7.0])
    ref = welch_test([1.0, 2.0, 3.0], [4.0, 5.0, 7.0])
    assert res.n_a == 3 and res.statistic == ref.statistic and "1 missing" in res.note


# --- compare_filters --------------------------------------------------------------------


def sample(rng, n, disconnected, ipm, lambda2_min, dmin_target):
    """n collision-free runs, ``disconnected`` of them disconnected; the metrics uniform on
    the given (low, high) ranges."""
    return {
        "collision": [False] * n,
        "disconnection": [True] * disconnected + [False] * (n - disconnected),
        "ipm": rng.uniform(*ipm, n).tolist(),
        "lambda2_min": rng.uniform(*lambda2_min, n).tolist(),
        "dmin_target": rng.uniform(*dmin_target, n).tolist(),
    }


@pytest.fixture
def results():
    rng = np.random.default_rng(3)
    n = 30
    lisic = sample(rng, n, 3, (0.0, 0.1), (1.0, 1.3), (5e3, 7e3))
    reactive = sample(rng, n, 15, (0.1, 0.3), (0.3, 0.6), (0.0, 1e3))
    groups = {}
    for s in ("hc-hc", "fc-hc"):
        groups[(s, "lisic")], groups[(s, "reactive")] = lisic, reactive
    return frame(groups, failed=2)


def test_compare_filters_gives_marks_to_the_better_filter(results):
    stats = compare_filters(results, "lisic", "reactive")
    assert list(stats.columns) == list(STATS_COLUMNS)
    assert len(stats) == 2 * len(TESTED_METRICS)
    better = stats.set_index(["setting", "metric"])["better"]
    for s in ("hc-hc", "fc-hc"):
        assert better[(s, "collision")] == ""  # both 0: undefined, no mark
        assert better[(s, "disconnection")] == "a"
        assert better[(s, "ipm")] == "a"
        assert better[(s, "lambda2_min")] == "a"  # higher is better
        assert better[(s, "dmin_target")] == "b"
    marks = significance_marks(stats)
    assert ("hc-hc", "lisic", "disconnection") in marks
    assert ("fc-hc", "reactive", "dmin_target") in marks
    assert not any(m[2] == "collision" for m in marks)
    assert len(marks) == 8


def test_compare_filters_leaves_failed_runs_out_and_matches_the_direct_tests(results):
    stats = compare_filters(results, "lisic", "reactive").set_index(["setting", "metric"])
    row = stats.loc[("hc-hc", "disconnection")]
    assert (row.n_a, row.n_b) == (30, 30)  # the 2 failed rows per group are not counted
    direct = proportion_test(3, 30, 15, 30)
    assert row.statistic == pytest.approx(direct.statistic)
    assert row.p_a_better == pytest.approx(direct.p_a_better)
    ok = results[(results["error"] == "") & (results["setting"] == "hc-hc")]
    a = ok.loc[ok["filter"] == "lisic", "ipm"].to_numpy()
    b = ok.loc[ok["filter"] == "reactive", "ipm"].to_numpy()
    t, nu = welch_by_hand(a, b)
    ipm = stats.loc[("hc-hc", "ipm")]
    assert ipm.statistic == pytest.approx(t) and ipm.df == pytest.approx(nu)
    assert ipm.value_a == pytest.approx(a.mean())


def test_swapping_the_pair_swaps_the_marks(results):
    ab = compare_filters(results, "lisic", "reactive")
    ba = compare_filters(results, "reactive", "lisic")
    assert significance_marks(ab) == significance_marks(ba)
    assert np.allclose(ab["p_a_better"], ba["p_b_better"], equal_nan=True)
    assert np.allclose(ab["statistic"], -ba["statistic"], equal_nan=True)


def test_alpha_decides_the_mark():
    # 4/40 vs 10/40: one-sided p ~ 0.034, significant at 0.05, not at 0.01.
    groups = {
        ("hc-hc", "lisic"): {"disconnection": [True] * 4 + [False] * 36},
        ("hc-hc", "reactive"): {"disconnection": [True] * 10 + [False] * 30},
    }
    res = frame(groups)
    p = compare_filters(res, metrics=["disconnection"]).iloc[0].p_a_better
    assert 0.01 < p < 0.05
    assert compare_filters(res, alpha=0.05, metrics=["disconnection"]).iloc[0].better == "a"
    assert compare_filters(res, alpha=0.01, metrics=["disconnection"]).iloc[0].better == ""


def test_compare_filters_refuses_unknown_filters_and_metrics(results):
    with pytest.raises(AnalysisError, match=r"unknown filter 'cbf'.*lisic, reactive"):
        compare_filters(results, "cbf", "reactive")
    with pytest.raises(AnalysisError, match="two different"):
        compare_filters(results, "lisic", "lisic")
    with pytest.raises(AnalysisError, match="unknown metrics"):
        compare_filters(results, metrics=["speed"])
    with pytest.raises(AnalysisError, match="alpha"):
        compare_filters(results, alpha=0.7)
