"""safeswarm.analysis.reproducibility: two runs of one study compared row by row and cell by
cell."""

import shutil

import numpy as np
import pandas as pd
import pytest

from safeswarm.analysis.reproducibility import cell_changes, reproducibility_report, row_differences
from safeswarm.analysis.stats import AnalysisError
from safeswarm.experiment import FilterSpec, PlannerSpec, Run, StudySpec, WorldSpec, run_study


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro") / "run"
    spec = StudySpec(
        world=WorldSpec("double-gyre"),
        n_missions=4,
        n_agents=4,
        hours=6.0,
        filters=(FilterSpec("passthrough"), FilterSpec("lisic")),
        planner=PlannerSpec(dx=10_000.0, scheme="eno2"),
    )
    run_study(spec, out, progress=False)
    return out


def _changed(rows: pd.DataFrame) -> pd.DataFrame:
    """The rows with one disconnection flipped and one d_min(T) moved by 1e-9 relative."""
    b = rows.copy()
    i = b.index[(b["setting"] == "hc-hc") & (b["filter"] == "passthrough")][0]
    b.loc[i, "disconnection"] = not bool(b.loc[i, "disconnection"])
    j = b.index[b["dmin_target"] > 0][0]
    b.loc[j, "dmin_target"] *= 1 + 1e-9
    return b


def test_identical_runs_have_no_differences_and_unchanged_cells(run_dir):
    rows = Run.open(run_dir).results
    assert row_differences(rows, rows.sample(frac=1.0, random_state=0)).empty  # order-free
    cells = cell_changes(rows, rows)
    assert ((cells["a"] == cells["b"]) | cells["a"].isna() & cells["b"].isna()).all()
    assert set(cells["definition"]) == {"text", "notebooks"}
    assert len(cells) == 2 * 4 * 5  # definitions x (settings x filters) x Table I metrics


def test_a_flipped_outcome_and_a_moved_float_are_counted(run_dir):
    rows = Run.open(run_dir).results
    diff = row_differences(rows, _changed(rows)).set_index("column")
    assert diff.loc["disconnection", "flipped"] == 1
    assert diff.loc["dmin_target", "max_rel_change"] == pytest.approx(1e-9, rel=1e-6)
    cells = cell_changes(rows, _changed(rows)).set_index(["definition", "setting", "filter"])
    cell = cells.loc[("text", "hc-hc", "passthrough")]
    moved = cell[cell["metric"] == "disconnection_rate"].iloc[0]
    assert abs(moved["change"]) == pytest.approx(1 / 4)
    assert moved["low"] <= moved["a"] <= moved["high"]
    assert moved["inside"] == bool(moved["low"] <= moved["b"] <= moved["high"])


def test_runs_of_other_missions_are_refused(run_dir):
    rows = Run.open(run_dir).results
    with pytest.raises(AnalysisError, match="different missions"):
        row_differences(rows, rows[rows["mission"] > 0])
    with pytest.raises(AnalysisError, match="different columns"):
        cell_changes(rows, rows.drop(columns=["ipm"]))


def test_the_report_names_provenances_rows_and_cells(run_dir, tmp_path):
    other = tmp_path / "other"
    shutil.copytree(run_dir, other)
    rows = pd.read_parquet(other / "results.parquet")
    _changed(rows).to_parquet(other / "results.parquet")
    text = reproducibility_report(Run.open(run_dir), Run.open(other))
    assert "What differs: nothing." in text  # same machine, same code
    assert "1 of 16 rows differ, in 2 columns" in text  # the same row moved twice
    assert "Table I: 2 of 40 cells (both definitions) changed" in text
    assert "| `disconnection` | 1 |  | 1 |" in text
    assert "| text | hc-hc | passthrough | disconnection_rate |" in text
    same = reproducibility_report(Run.open(run_dir), Run.open(run_dir))
    assert "All 16 rows are identical bit for bit." in same
    assert np.isfinite(cell_changes(rows, rows)["a"]).any()
