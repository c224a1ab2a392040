"""Candidate layers against a baseline (issue 18, section 3): the verdicts and their tests."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps
from statsmodels.stats.multitest import multipletests

from safeswarm.analysis.candidates import Source, candidate_table, candidates_markdown
from safeswarm.analysis.paired import rate_non_inferiority
from safeswarm.analysis.stats import AnalysisError


def _rows(label: str, missions, disconnected, dmin_m, collided=None, setting="hc-hc"):
    n = len(missions)
    return pd.DataFrame(
        {
            "mission": list(missions),
            "setting": setting,
            "filter": label,
            "disconnection": np.asarray(disconnected, bool),
            "collision": np.zeros(n, bool) if collided is None else np.asarray(collided, bool),
            "dmin_target": np.asarray(dmin_m, float),
            "reached_fraction": np.full(n, 0.5),
            "error": "",
        }
    )


RNG = np.random.default_rng(7)
N = 240
BASE = _rows("lisic", range(N), RNG.random(N) < 0.15, RNG.gamma(2.0, 3000.0, N))


def test_a_lower_dmin_at_equal_rates_meets_and_the_p_values_are_the_paired_tests():
    cand = _rows("cand", range(N), BASE["disconnection"], BASE["dmin_target"] * 0.6)
    table = candidate_table(BASE, [cand])
    (row,) = table.itertuples(index=False)
    paired = sps.ttest_1samp(cand["dmin_target"] - BASE["dmin_target"], 0.0, alternative="less")
    assert row.p_dmin_lower == pytest.approx(paired.pvalue, rel=1e-9)
    assert row.dmin_diff_km == pytest.approx((cand["dmin_target"] - BASE["dmin_target"]).mean()
                                             / 1e3)  # fmt: skip
    # equal rates on every mission: D = 0, non-inferiority within 3 points from the bound
    r, s, t, u = int(BASE["disconnection"].sum()), 0, 0, N - int(BASE["disconnection"].sum())
    assert row.disconnection_diff == 0.0
    assert row.p_disconnection == pytest.approx(rate_non_inferiority(r, s, t, u, 0.03))
    # Holm over the table's three p-values
    raw = [row.p_disconnection, row.p_collision, row.p_dmin_lower]
    holm = [row.p_disconnection_holm, row.p_collision_holm, row.p_dmin_lower_holm]
    np.testing.assert_allclose(holm, multipletests(raw, method="holm")[1])
    assert row.meets and row.why == ""
    assert row.n == N
    assert row.dmin_km == pytest.approx(cand["dmin_target"].mean() / 1e3)
    sem = cand["dmin_target"].std(ddof=1) / np.sqrt(N) / 1e3
    assert row.dmin_km_ci == pytest.approx(1.96 * sem)


def test_more_disconnections_or_too_few_missions_fail_and_say_why():
    worse = BASE["disconnection"].to_numpy() | (np.arange(N) % 4 == 0)
    cand = _rows("cand", range(N), worse, BASE["dmin_target"] * 0.6)
    (row,) = candidate_table(BASE, [cand]).itertuples(index=False)
    base = BASE["disconnection"].to_numpy()
    s, t = int(np.sum(worse & ~base)), int(np.sum(~worse & base))
    assert t == 0 and row.disconnection_diff == pytest.approx(s / N)
    assert not row.meets and "disconnection not within 3 pt" in row.why
    # a wider margin than the paired difference's upper bound lets it through
    (wide,) = candidate_table(BASE, [cand], margin_disconnection=0.5).itertuples(index=False)
    assert wide.disconnection_diff_hi < 0.5 and wide.meets
    few = _rows("few", range(50), BASE["disconnection"][:50], BASE["dmin_target"][:50] * 0.1)
    (row,) = candidate_table(BASE, [few]).itertuples(index=False)
    assert row.n == 50 and not row.meets and "50 < 200 missions" in row.why
    with pytest.raises(AnalysisError, match="margin of collision"):
        candidate_table(BASE, [cand], margin_collision=0.0)


def test_only_the_missions_both_have_are_compared():
    cand = _rows("cand", range(100, 340), np.zeros(N, bool), np.full(N, 1000.0))
    (row,) = candidate_table(BASE, [cand], min_missions=1).itertuples(index=False)
    assert row.n == 140
    expected = BASE[BASE["mission"] >= 100]
    assert row.baseline_dmin_km == pytest.approx(expected["dmin_target"].mean() / 1e3)
    assert row.baseline_disconnection == pytest.approx(expected["disconnection"].mean())
    text = candidates_markdown(candidate_table(BASE, [cand], min_missions=1), "LISIC")
    assert "| cand | HC-HC | 140 |" in text and "vs LISIC" in text


def test_sources_parse_and_bad_ones_are_refused():
    assert Source.parse("paper/run:lisic") == Source(Path("paper/run"), "lisic", "lisic")
    assert Source.parse("a/b:cbf=CBF").label == "CBF"
    with pytest.raises(AnalysisError, match="RUN:FILTER"):
        Source.parse("paper/run")
    with pytest.raises(AnalysisError, match="baseline's label"):
        candidate_table(BASE, [BASE])
