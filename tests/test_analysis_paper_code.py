"""safeswarm.analysis.paper_code: the summary of the original code's metrics, with the inspect
notebook's mission filter (common missions, HC-HC feasibility of B, |fiedler_min|),
against hand computations on a hand-made results frame; and end to end from a tiny study."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from safeswarm.analysis.paper_code import (
    SUMMARY_NAME,
    has_paper_code,
    paper_code_results,
    paper_code_summary,
    write_paper_code_summary,
)
from safeswarm.analysis.report import write_report
from safeswarm.analysis.tables import summary
from safeswarm.evaluation.paper_code import KEYS, PREFIX
from safeswarm.experiment import FilterSpec, PlannerSpec, StudySpec, WorldSpec, run_study
from safeswarm.experiment.rundir import normalise_results

FILTERS = ("passthrough", "reactive", "lisic")


def _row(setting, mission, filt, *, reached=1.0, lam2=0.5, ipm=0.0, dmin=1000.0, coll=False,
         disc=False, error=""):  # fmt: skip
    """One run: the normal columns hold 99 (so that a mix-up shows), paper_code_ the given."""
    row = {"mission": mission, "setting": setting, "filter": filt, "error": error}
    row.update(collision=True, disconnection=True, ipm=99.0, lambda2_min=99.0)
    row.update(dmin_target=99.0, reached_fraction=0.0, min_pair_distance=99.0)
    row.update(mean_interference=0.25, failure_rate=0.0, filter_ms_per_step=1.0)
    paper = dict(collision=coll, disconnection=disc, ipm=ipm, lambda2_min=lam2,
                 dmin_target=dmin, reached_fraction=reached, min_pair_distance=500.0)  # fmt: skip
    if error:
        paper = dict.fromkeys(paper, math.nan)
    row.update({PREFIX + k: v for k, v in paper.items()})
    return row


def _results() -> pd.DataFrame:
    """HC-HC: mission 0 kept; 1: B reached 90 % (dropped); 2: lisic failed (only its
    failed row stays); 3: reactive's lambda2 undefined (dropped). FC-HC: missions 0 and 1
    kept although B reached only half in mission 1."""
    rows = []
    for f in FILTERS:
        rows.append(_row("hc-hc", 0, f, lam2={"lisic": -1e-17}.get(f, 1.0), ipm=0.5,
                         dmin=2000.0, disc=f == "lisic"))  # fmt: skip
        rows.append(_row("hc-hc", 1, f, reached=0.9 if f == "passthrough" else 1.0))
        rows.append(_row("hc-hc", 2, f, error="RuntimeError: x" if f == "lisic" else ""))
        rows.append(_row("hc-hc", 3, f, lam2=math.nan if f == "reactive" else 1.0))
        rows.append(_row("fc-hc", 0, f, lam2=2.0, ipm=1.0, dmin=4000.0, coll=True))
        rows.append(_row("fc-hc", 1, f, reached=0.5, lam2=-4.0, ipm=2.0, dmin=6000.0,
                         disc=True))  # fmt: skip
    return normalise_results(pd.DataFrame(rows))


def test_results_keep_the_notebooks_missions():
    kept = paper_code_results(_results())
    hc = kept[kept["setting"] == "hc-hc"]
    ok = hc[hc["error"] == ""]
    assert sorted(ok["mission"].unique()) == [0]  # 1: infeasible; 2, 3: not common
    assert list(hc[hc["error"] != ""]["filter"]) == ["lisic"]  # the failed run stays
    fc = kept[kept["setting"] == "fc-hc"]
    assert sorted(fc["mission"].unique()) == [0, 1] and len(fc) == 6  # no drop in FC-HC
    # the paper-code values replace the normal ones, lambda2 by its absolute value
    assert not any(c.startswith(PREFIX) for c in kept.columns)
    row = ok[ok["filter"] == "lisic"].iloc[0]
    assert row["lambda2_min"] == 1e-17 and row["ipm"] == 0.5 and row["dmin_target"] == 2000.0
    assert bool(row["disconnection"]) and not bool(row["collision"])


def test_summary_equals_a_hand_computation():
    results = _results()
    table = paper_code_summary(results)
    normal = summary(results)
    assert list(table.columns) == list(normal.columns)
    assert list(zip(table["setting"], table["filter"], strict=True)) == list(
        zip(normal["setting"], normal["filter"], strict=True)
    )
    t = table.set_index(["setting", "filter"])
    assert t.loc[("hc-hc", "passthrough"), "n_missions"] == 1
    assert t.loc[("hc-hc", "lisic"), "n_missions"] == 1
    assert t.loc[("hc-hc", "lisic"), "n_failed"] == 1
    assert t.loc[("hc-hc", "lisic"), "lambda2_min_mean"] == pytest.approx(1e-17)
    assert t.loc[("hc-hc", "lisic"), "disconnection_rate"] == 1.0
    assert t.loc[("hc-hc", "reactive"), "disconnection_rate"] == 0.0
    assert t.loc[("hc-hc", "reactive"), "dmin_target_km_mean"] == pytest.approx(2.0)
    assert t.loc[("hc-hc", "reactive"), "reached_fraction_mean"] == 1.0
    fc = t.loc[("fc-hc", "reactive")]
    assert fc["n_missions"] == 2 and fc["n_failed"] == 0
    assert fc["lambda2_min_mean"] == pytest.approx((2.0 + 4.0) / 2)  # mean of |fiedler_min|
    assert fc["ipm_mean"] == pytest.approx(1.5)
    assert fc["ipm_sem"] == pytest.approx(np.std([1.0, 2.0], ddof=1) / math.sqrt(2))
    assert fc["dmin_target_km_mean"] == pytest.approx(5.0)
    assert fc["collision_rate"] == 0.5 and fc["disconnection_rate"] == 0.5
    assert fc["reached_fraction_mean"] == pytest.approx(0.75)
    # the columns without a paper-code variant keep the runs' values
    assert fc["interference_mean"] == 0.25


def test_without_the_baseline_no_hc_hc_mission_is_kept():
    results = _results()
    results = results[results["filter"] != "passthrough"]
    t = paper_code_summary(results).set_index(["setting", "filter"])
    assert t.loc[("hc-hc", "reactive"), "n_missions"] == 0
    assert math.isnan(t.loc[("hc-hc", "reactive"), "ipm_mean"])
    assert t.loc[("fc-hc", "reactive"), "n_missions"] == 2


def test_write_only_with_the_columns(tmp_path):
    results = _results()
    assert has_paper_code(results)
    path = write_paper_code_summary(results, tmp_path)
    assert path == tmp_path / SUMMARY_NAME
    back = pd.read_csv(path)
    assert list(back.columns) == list(summary(results).columns)
    old = results.drop(columns=[PREFIX + k for k in KEYS])
    assert not has_paper_code(old)
    assert write_paper_code_summary(old, tmp_path / "old") is None
    assert not (tmp_path / "old").exists()
    with pytest.raises(KeyError, match="paper_code_"):
        paper_code_results(old)


def test_study_rows_and_report_carry_the_variant(tmp_path):
    spec = StudySpec(
        world=WorldSpec("double-gyre"),
        n_missions=1,
        n_agents=3,
        hours=3.0,
        filters=(FilterSpec("passthrough"), FilterSpec("lisic")),
        planner=PlannerSpec(dx=10_000.0, scheme="eno2"),
    )
    results = run_study(spec, tmp_path / "run", progress=False)
    for key in KEYS:
        assert PREFIX + key in results, key
    assert str(results[PREFIX + "disconnection"].dtype) == "boolean"
    ok = results[results["error"] == ""]
    assert len(ok) == len(results)
    # the same trajectories: both variants see the same closest pair (no frame: planar)
    np.testing.assert_allclose(
        ok[PREFIX + "min_pair_distance"], ok["min_pair_distance"], rtol=1e-12
    )
    write_report(tmp_path / "run", tmp_path / "rep", None, compare=("lisic", "passthrough"))
    table = pd.read_csv(tmp_path / "rep" / SUMMARY_NAME)
    assert list(table.columns) == list(summary(results).columns)
    assert list(table["filter"]) == list(summary(results)["filter"])
