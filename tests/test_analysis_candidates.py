"""Candidate layers against a baseline (issue 18, section 3): the verdicts and their tests."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps
from statsmodels.stats.proportion import proportions_ztest

from safeswarm.analysis.candidates import Source, candidate_table, candidates_markdown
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


def test_a_lower_dmin_at_equal_rates_meets_and_the_p_values_are_the_tests():
    cand = _rows("cand", range(N), BASE["disconnection"], BASE["dmin_target"] * 0.6)
    (row,) = candidate_table(BASE, [cand]).itertuples(index=False)
    welch = sps.ttest_ind(cand["dmin_target"], BASE["dmin_target"], equal_var=False,
                          alternative="less")  # fmt: skip
    assert row.p_dmin_lower == pytest.approx(welch.pvalue, rel=1e-9)
    assert row.p_disconnection_higher == pytest.approx(0.5, abs=1e-12)  # equal rates: z = 0
    assert row.meets and row.why == ""
    assert row.n == N
    assert row.dmin_km == pytest.approx(cand["dmin_target"].mean() / 1e3)
    sem = cand["dmin_target"].std(ddof=1) / np.sqrt(N) / 1e3
    assert row.dmin_km_ci == pytest.approx(1.96 * sem)


def test_more_disconnections_or_too_few_missions_fail_and_say_why():
    worse = BASE["disconnection"].to_numpy() | (np.arange(N) % 4 == 0)
    cand = _rows("cand", range(N), worse, BASE["dmin_target"] * 0.6)
    (row,) = candidate_table(BASE, [cand]).itertuples(index=False)
    k = [int(worse.sum()), int(BASE["disconnection"].sum())]
    p = proportions_ztest(k, [N, N], alternative="larger")[1]
    assert row.p_disconnection_higher == pytest.approx(p, rel=1e-9)
    assert not row.meets and row.why.startswith("disconnection higher")
    few = _rows("few", range(50), BASE["disconnection"][:50], BASE["dmin_target"][:50] * 0.1)
    (row,) = candidate_table(BASE, [few]).itertuples(index=False)
    assert row.n == 50 and not row.meets and "50 < 200 missions" in row.why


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
