"""The metric registry (safeswarm.evaluation.metrics.METRICS) is the one source of every metric's
column, unit, dtype, scale, direction, test and headers: every evaluate column has one
entry, and the summary, format_summary, summary.csv, Table I, the tests, the sweep table
and the figure axes are derived from it. The summary is checked against a hand computation."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from statsmodels.stats.proportion import proportion_confint

import safeswarm.analysis.figures as F
from safeswarm import SwarmParams
from safeswarm.analysis import paper_numbers, stats, tables
from safeswarm.evaluation.metrics import METRICS, UNITS, Metric, evaluate
from safeswarm.experiment import FilterSpec, format_summary, summary, sweep
from safeswarm.experiment.results_summary import SUMMARY_COLUMNS, SUMMARY_METRICS
from safeswarm.experiment.rundir import normalise_results
from safeswarm.missions import Mission
from safeswarm.trajectory import trajectory_dataset

PAPER = Path(__file__).resolve().parents[1] / "paper" / "lattice"  # the committed report


def _trajectory():
    """Three vessels drifting apart along x for 3 h (1800 s steps)."""
    t = 1800.0 * np.arange(7)
    x = np.array([0.0, 4000.0, 8000.0])[None, :] * (1 + t[:, None] / 3600.0)
    pos = np.stack([x, np.zeros_like(x)], axis=-1)
    mission = Mission(t0=0.0, starts=pos[0], target=(50_000.0, 0.0), target_radius=11_100.0)
    return trajectory_dataset(t, pos, params=SwarmParams(), mission=mission)


def test_every_evaluate_column_has_exactly_one_entry():
    row = evaluate(_trajectory())
    evaluated = [c for c, m in METRICS.items() if m.source == "evaluate"]
    assert list(row) == evaluated  # one entry each, in evaluate's order, nothing more
    assert all(key == m.column for key, m in METRICS.items())
    assert dict(UNITS) == {c: METRICS[c].unit for c in evaluated}
    kinds = {bool: "indicator", int: "count", float: "float"}
    assert {c: kinds[type(v)] for c, v in row.items()} == {c: METRICS[c].kind for c in row}
    # the runner's row columns follow, and the store's dtypes come from the kinds
    runner = [c for c, m in METRICS.items() if m.source == "runner"]
    assert evaluated + runner == list(METRICS)
    df = normalise_results(pd.DataFrame([{"mission": 0, "setting": "s", "filter": "f", **row}]))
    for c in row:
        want = {"indicator": "boolean", "count": "Int64", "float": "float64"}[METRICS[c].kind]
        assert str(df[c].dtype) == want, c


def test_entries_are_consistent():
    for m in METRICS.values():
        assert isinstance(m, Metric)
        assert (m.test == "z") == (m.kind == "indicator" and m.test is not None), m.column
        assert m.test is None or m.better is not None, m.column
        assert bool(m.display_unit) == (m.scale != 1.0), m.column
        assert m.kind != "indicator" or m.scale == 1.0, m.column  # rates are fractions
        assert not m.percent or m.kind == "indicator" or m.unit == "-", m.column
        assert bool(m.markdown) == bool(m.latex), m.column
        if m.header:
            assert ("%" in m.header) == m.percent, m.column
            assert not m.display_unit or m.display_unit in m.header, m.column
    summarised = [m.summary_column for m in SUMMARY_METRICS]
    assert len(set(summarised)) == len(summarised)
    assert METRICS["dmin_target"].scale == 1e-3 and METRICS["dmin_target"].shown_unit == "km"


def test_every_table_column_is_derived_from_the_registry():
    columns = ["setting", "filter", "n_missions", "n_failed"]
    for m in SUMMARY_METRICS:
        columns += [m.summary_column] + ([m.sem_column] if m.test else [])
    assert list(SUMMARY_COLUMNS) == columns
    assert tables.SUMMARY_COLUMNS is SUMMARY_COLUMNS and tables.summary is summary
    # the committed summary.csv and sweep.csv keep their column names (a run made before an
    # optional metric existed lacks only that metric's columns)
    committed = list(pd.read_csv(PAPER / "summary.csv", nrows=0).columns)
    optional = {m.summary_column for m in SUMMARY_METRICS if m.optional}
    assert committed == [c for c in columns if c in committed]
    assert set(columns) - set(committed) <= optional
    swept = pd.read_csv(PAPER / "sweep" / "sweep.csv", nrows=0).columns
    assert list(swept[-len(sweep.SWEEP_METRICS) :]) == list(sweep.SWEEP_METRICS)
    # Table I: the summary metrics with Table I headers, all tested
    assert tables.TABLE1_COLUMNS == tuple(m for m in SUMMARY_METRICS if m.markdown)
    assert all(METRICS[m.column] is m and m.test for m in tables.TABLE1_COLUMNS)
    assert paper_numbers.TABLE1_METRICS == tuple(m.summary_column for m in tables.TABLE1_COLUMNS)
    assert [f.name for f in dataclasses.fields(paper_numbers.PaperRow)][2:] == list(
        paper_numbers.TABLE1_METRICS
    )
    # the tests: every tested metric, in Table I order
    assert tuple(stats.TESTED_METRICS.values()) == tables.TABLE1_COLUMNS
    # the sweep table's metrics, and the figures' energy columns
    assert all(METRICS[m.column] is m for m in sweep.SWEEP_METRICS.values())
    assert F.THEORY_COLUMNS == {
        c: METRICS[c].symbol for c in ("energy_holds_fraction", "energy_implication_ok_fraction")
    }


def _frame() -> pd.DataFrame:
    """A: 4 good runs and 1 failed; B: 2 runs, one d_min(T) missing; C: only a failed run."""
    rows = [
        ("A", True, 0.1, 1.0, 1000.0, ""),
        ("A", False, 0.2, 2.0, 2000.0, ""),
        ("A", False, 0.3, 1.0, 4000.0, ""),
        ("A", False, 0.4, 2.0, 5000.0, ""),
        ("A", True, 99.0, 99.0, 1e9, "RuntimeError: boom"),
        ("B", True, 0.5, 0.5, 7000.0, ""),
        ("B", True, 0.5, 0.5, np.nan, ""),
        ("C", True, 9.0, 9.0, 9.0, "ValueError: bad"),
    ]
    df = pd.DataFrame(
        rows, columns=["filter", "collision", "ipm", "lambda2_min", "dmin_target", "error"]
    )
    df.insert(0, "setting", "hc-hc")
    df.insert(0, "mission", range(len(df)))
    df["disconnection"] = df["collision"]
    df["reached_fraction"], df["mean_interference"], df["failure_rate"] = 0.5, 0.25, 0.0
    df["filter_ms_per_step"] = [1.0, 2.0, 3.0, 4.0, 0.0, 5.0, 5.0, 0.0]
    return normalise_results(df)


def test_summary_equals_a_hand_computation():
    table = summary(_frame())
    assert list(table.columns) == [c for c in SUMMARY_COLUMNS if not c.startswith("energy_")]
    # (the optional energy columns only with the results' energy check)
    table = table.set_index("filter")
    a, b, c = table.loc["A"], table.loc["B"], table.loc["C"]
    assert (a.n_missions, a.n_failed, b.n_missions, c.n_missions, c.n_failed) == (4, 1, 2, 0, 1)
    # rates as fractions, binomial SEM sqrt(r (1 - r) / n)
    assert a.collision_rate == 0.25 and b.disconnection_rate == 1.0
    assert a.collision_rate_sem == pytest.approx(math.sqrt(0.25 * 0.75 / 4), rel=1e-15)
    assert b.collision_rate_sem == 0.0
    # means in the display unit: d_min(T) of 1, 2, 4, 5 km -> 3 km, s = sqrt(10/3) km
    assert a.dmin_target_km_mean == pytest.approx(3.0, rel=1e-15)
    assert a.dmin_target_km_sem == pytest.approx(math.sqrt(10 / 3) / 2, rel=1e-14)
    assert a.ipm_mean == pytest.approx(0.25) and a.ipm_sem == pytest.approx(
        math.sqrt(((0.15**2 + 0.05**2) * 2) / 3) / 2
    )
    assert a.lambda2_min_sem == pytest.approx(math.sqrt(4 * 0.25 / 3) / 2)
    # B: the missing d_min(T) is left out (n = 1: no SEM)
    assert b.dmin_target_km_mean == pytest.approx(7.0) and math.isnan(b.dmin_target_km_sem)
    assert a.filter_ms_per_step_mean == 2.5 and a.interference_mean == 0.25
    # C: no successful run, no numbers
    assert math.isnan(c.collision_rate) and math.isnan(c.ipm_mean)
    with_energy = _frame().assign(energy_holds_fraction=[0.5, 1.0, 1.0, 1.0, 0.0, 0.2, 0.4, 0])
    row = summary(with_energy).set_index("filter").loc["A"]
    assert row.energy_holds_fraction_mean == pytest.approx(0.875)
    assert "energy_implication_ok_fraction_mean" not in row


def test_format_summary_prints_the_registry_headers_and_percent():
    text = format_summary(summary(_frame()))
    lines = text.splitlines()
    assert lines[0] == "HC-HC"
    heads = ["filter", "runs", "errors", *(m.header for m in SUMMARY_METRICS if m.header)]
    assert lines[1].split() == " ".join(heads).split()
    a = lines[2].split()
    # runs, errors, coll. % and disconn. % (1 of 4) with their 95 % Wilson intervals, IPM
    low, high = proportion_confint(1, 4, alpha=0.05, method="wilson")
    wilson = [f"[{100 * low:.0f},", f"{100 * high:.0f}]"]
    assert a[:11] == ["A", "5", "1", "25", *wilson, "25", *wilson, "0.25", "1.5"]
    assert a[11] == "3"  # centroid d_min km
    assert lines[4].split()[1:4] == ["1", "1", "-"]  # C: one run, failed, no numbers


def test_sweep_table_copies_the_summary_columns():
    df = _frame()
    points = [FilterSpec("lisic", label=k) for k in ("A", "B")]
    table = sweep.sweep_table(df, points, [])
    ours = summary(df).set_index("filter")
    assert table["filter"].tolist() == ["A", "B"]
    assert table["n_runs"].tolist() == [5, 2] and table["n_errors"].tolist() == [1, 0]
    for name, metric in sweep.SWEEP_METRICS.items():
        np.testing.assert_array_equal(table[name], ours.loc[["A", "B"], metric.summary_column])


def test_stats_rows_name_the_registry_test_and_unit():
    df = _frame()
    rows = stats.compare_filters(df, "A", "B").set_index("metric")
    for name, metric in stats.TESTED_METRICS.items():
        assert rows.at[name, "test"] == metric.test
        assert rows.at[name, "unit"] == ("fraction" if metric.kind == "indicator" else metric.unit)
    # the tests compare stored values (m); the summary shows km
    assert rows.at["dmin_target", "value_a"] == pytest.approx(3000.0)
