"""Comparisons declared in a study spec (safeswarm.experiment.hypotheses) and their judging
(safeswarm.analysis.hypotheses): the spec checks them, stores them, refuses a resume under
changed ones, and the verdicts are paired tests under Holm's correction."""

import numpy as np
import pandas as pd
import pytest
from statsmodels.stats.multitest import multipletests
from test_experiment_run import small_spec

from safeswarm.analysis.hypotheses import hypotheses_markdown, judge, judge_run
from safeswarm.analysis.paired import paired_means, paired_rates
from safeswarm.errors import StudyError
from safeswarm.experiment import FilterSpec, Run, StudySpec, WorldSpec, run_study
from safeswarm.experiment.hypotheses import Hypothesis
from safeswarm.experiment.spec import spec_from_dict

FILTERS = (FilterSpec("passthrough"), FilterSpec("lisic"))


def _entry(**changes):
    base = {"candidate": "lisic", "baseline": "passthrough", "metric": "disconnection",
            "claim": "non-inferiority", "margin": 0.03, "n_missions": 3}  # fmt: skip
    return {**base, **changes}


def _spec_dict(*entries, **top):
    d = StudySpec(world=WorldSpec("double-gyre"), n_missions=3, filters=FILTERS).to_dict()
    d["hypotheses"] = list(entries)
    return {**d, **top}


def test_a_spec_reads_checks_and_writes_its_hypotheses():
    spec = spec_from_dict(_spec_dict(_entry(), _entry(metric="dmin_target", claim="superiority",
                                                      margin=0.0, settings=["fc-hc"])))  # fmt: skip
    assert [h.metric for h in spec.hypotheses] == ["disconnection", "dmin_target"]
    assert spec.hypotheses[1].settings == ("fc-hc",)
    assert spec_from_dict(spec.to_dict()) == spec
    assert "hypotheses" not in StudySpec(filters=FILTERS).to_dict()  # old spec.json unchanged


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        (_entry(candidate="cbf"), r"hypotheses\[0\].candidate: 'cbf' is not a filter"),
        (_entry(settings=["hc-fc"]), r"hypotheses\[0\].settings: \['hc-fc'\] not in"),
        (_entry(n_missions=5), r"n_missions: 5 is more than the study's 3"),
        (_entry(margin=0.0), r"non-inferiority margin is > 0"),
        (_entry(claim="superiority"), r"a superiority claim has margin 0"),
        (_entry(claim="better"), r"claim: expected one of"),
        (_entry(metric="mean_weight"), r"'mean_weight' has no direction of better"),
        (_entry(baseline="lisic"), r"the same filter 'lisic'"),
        (_entry(alpha=0.6), r"alpha: must lie in \(0, 0.5\)"),
        (_entry(margin="3 %"), r"hypotheses\[0\].margin: expected a finite number, got '3 %'"),
        (_entry(n=3), r"unknown keys \['n'\]"),
        ({"candidate": "lisic"}, r"missing keys \['baseline', 'metric', 'claim', 'n_missions'\]"),
    ],
)
def test_a_hypothesis_that_does_not_fit_its_study_is_refused(entry, message):
    with pytest.raises(StudyError, match=message):
        spec_from_dict(_spec_dict(entry))


def test_one_family_has_one_alpha():
    with pytest.raises(StudyError, match="one family, one alpha"):
        spec_from_dict(_spec_dict(_entry(), _entry(metric="collision", alpha=0.01)))


def test_hypotheses_are_written_before_the_run_and_cannot_change_on_resume(tmp_path):
    """spec.json holds the declared comparisons; the same directory refuses a study whose
    hypotheses differ (they cannot be edited after the rows are seen)."""
    declared = (Hypothesis("lisic", "passthrough", "collision", "non-inferiority", 3, 0.05),)
    spec = small_spec(filters=FILTERS, hypotheses=declared)
    run_study(spec, tmp_path / "run", progress=False)
    run = Run.open(tmp_path / "run")
    assert run.spec.hypotheses == declared
    table = judge_run(run)
    assert list(table["setting"]) == ["hc-hc", "fc-hc"]
    assert set(table["verdict"]) <= {"supported", "not supported"}
    changed = (Hypothesis("lisic", "passthrough", "collision", "non-inferiority", 3, 0.2),)
    with pytest.raises(StudyError, match=r"spec differs in \['hypotheses'\]"):
        run_study(small_spec(filters=FILTERS, hypotheses=changed), tmp_path / "run",
                  progress=False)  # fmt: skip


def _results(n: int, rng: np.random.Generator) -> pd.DataFrame:
    """Rows of two filters on n missions, one setting: the candidate disconnects less and
    reaches more; mission 1's candidate run failed."""
    base_disc = rng.uniform(size=n) < 0.4
    cand_disc = base_disc & (rng.uniform(size=n) < 0.5)
    base_reach = rng.uniform(0.2, 0.6, n)
    rows = []
    for m in range(n):
        rows.append(
            {
                "mission": m,
                "setting": "hc-hc",
                "filter": "b",
                "error": "",
                "disconnection": base_disc[m],
                "reached_fraction": base_reach[m],
            }
        )
        rows.append({"mission": m, "setting": "hc-hc", "filter": "c",
                     "error": "boom" if m == 1 else "", "disconnection": cand_disc[m],
                     "reached_fraction": base_reach[m] + rng.normal(0.05, 0.05)})  # fmt: skip
    return pd.DataFrame(rows)


def test_verdicts_are_paired_tests_under_holm():
    rng = np.random.default_rng(6)
    results = _results(60, rng)
    hyps = (
        Hypothesis("c", "b", "disconnection", "superiority", 60),
        Hypothesis("c", "b", "reached_fraction", "superiority", 60),
        Hypothesis("c", "b", "reached_fraction", "non-inferiority", 60, margin=0.01),
    )
    table = judge(results, hyps, ("hc-hc",))
    assert list(table["n"]) == [59, 59, 59]  # mission 1 failed for the candidate: left out
    ok = results[results["mission"] != 1]
    c, b = (ok[ok["filter"] == k].set_index("mission") for k in ("c", "b"))
    expected = [
        paired_rates(c["disconnection"].to_numpy(bool), b["disconnection"].to_numpy(bool)).p,
        paired_means(-c["reached_fraction"].to_numpy(), -b["reached_fraction"].to_numpy()).p,
        paired_means(-c["reached_fraction"].to_numpy(), -b["reached_fraction"].to_numpy(),
                     margin=0.01).p,
    ]  # fmt: skip
    np.testing.assert_allclose(table["p"], expected, rtol=1e-12)
    reject, adjusted, _, _ = multipletests(expected, 0.05, method="holm")
    np.testing.assert_allclose(table["p_holm"], adjusted, rtol=1e-12)
    assert list(table["verdict"]) == ["supported" if r else "not supported" for r in reject]
    # higher is better: the values keep their own sign, the difference is candidate - baseline
    reach = table.iloc[1]
    diff = (c["reached_fraction"] - b["reached_fraction"]).mean()
    assert reach["difference"] == pytest.approx(diff) and reach["difference"] > 0
    assert reach["low"] < reach["difference"] < reach["high"]
    assert "| 1 | hc-hc | c vs b: reached_fraction superiority | 59 |" in hypotheses_markdown(table)


def test_no_verdict_before_the_declared_missions():
    results = _results(30, np.random.default_rng(7))
    table = judge(results, (Hypothesis("c", "b", "disconnection", "superiority", 40),), ("hc-hc",))
    assert table["verdict"].tolist() == ["pending (30 of 40)"]
    assert table["p_holm"].isna().all() and table["p"].notna().all()


def test_analyse_judges_the_declared_hypotheses_first(tmp_path, capsys):
    """``safeswarm analyse`` of a study without RC: its tables compare the declared pair, and
    the verdicts are written and printed before the exploratory tables."""
    from safeswarm.cli import main

    declared = (Hypothesis("lisic", "passthrough", "collision", "non-inferiority", 3, 0.05),)
    run_study(small_spec(filters=FILTERS, hypotheses=declared), tmp_path / "run", progress=False)
    out = tmp_path / "report"
    assert main(["analyse", str(tmp_path / "run"), "--out", str(out), "--no-figures"]) == 0
    printed = capsys.readouterr().out
    assert printed.index("Declared hypotheses") < printed.index("exploratory")
    table = pd.read_csv(out / "hypotheses.csv")
    assert list(table["setting"]) == ["hc-hc", "fc-hc"] and table["p_holm"].notna().all()
    assert (out / "hypotheses.md").read_text() in printed
    report = (out / "README.md").read_text()
    assert report.index("## Declared hypotheses (confirmatory)") < report.index("## Table I")


def test_a_fault_study_names_the_level_each_hypothesis_compares_at():
    levels = [{}, {"noise": {"sigma": 100.0}}]
    spec = spec_from_dict(_spec_dict(_entry(fault="noise_sigma100"), faults=levels))
    assert spec.hypotheses[0].fault == "noise_sigma100"
    assert spec_from_dict(spec.to_dict()) == spec
    with pytest.raises(StudyError, match=r"hypotheses\[0\].fault: '' is not a fault level"):
        spec_from_dict(_spec_dict(_entry(), faults=levels))
    with pytest.raises(StudyError, match=r"fault: 'noise_sigma1' is not a fault level"):
        spec_from_dict(_spec_dict(_entry(fault="noise_sigma1"), faults=levels))
    with pytest.raises(StudyError, match="given, but the study has no fault levels"):
        spec_from_dict(_spec_dict(_entry(fault="none")))
    # a study without faults writes no fault key: the spec.json of earlier runs stays the same
    assert "fault" not in spec_from_dict(_spec_dict(_entry())).to_dict()["hypotheses"][0]


def test_a_hypothesis_under_a_fault_level_pairs_only_that_levels_rows():
    rng = np.random.default_rng(8)
    quiet, faulty = _results(40, rng), _results(40, rng)
    # under the fault the candidate disconnects on every mission: no longer better
    faulty.loc[faulty["filter"] == "c", "disconnection"] = True
    results = pd.concat([quiet.assign(fault="none"), faulty.assign(fault="noise_sigma100")])
    hyps = tuple(Hypothesis("c", "b", "disconnection", "superiority", 40, fault=level)
                 for level in ("none", "noise_sigma100"))  # fmt: skip
    table = judge(results, hyps, ("hc-hc",))
    assert list(table["fault"]) == ["none", "noise_sigma100"]
    for row, rows in zip(table.itertuples(), (quiet, faulty), strict=True):
        ok = rows[rows["mission"] != 1]
        c, b = (ok[ok["filter"] == k]["disconnection"].to_numpy(bool) for k in ("c", "b"))
        assert row.p == pytest.approx(paired_rates(c, b).p, rel=1e-12)
    assert table["p"].iloc[1] == 1.0 and table["p"].iloc[0] < 0.05
    assert "superiority under `noise_sigma100`" in hypotheses_markdown(table)
