"""The discussions rendered from data: each committed text is what its script writes from the
committed tables, and each table is what the analysis computes from the committed rows.

`paper/beyond/confirm/write_discussion.py`, `paper/robustness/write_discussion.py` and
`paper/decentralised/write_discussion.py` fill their texts from `hypotheses.csv`,
`robustness.csv`, `level_comparisons.csv` and the rows, and `paper/fleet_size/write_report.py`
its README and discussion from `summary.csv`; a number edited by hand in a
discussion, or a table left behind by its run, fails here.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from safeswarm.analysis.hypotheses import judge_run
from safeswarm.analysis.robustness import level_comparisons, robustness_table
from safeswarm.experiment import Run

PAPER = Path(__file__).resolve().parents[1] / "paper"


def _script(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem + "_" + path.parent.name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _same_table(computed: pd.DataFrame, committed: pd.DataFrame) -> None:
    """Equal column by column: numbers to 1e-12 relative, the rest as text."""
    assert list(computed.columns) == list(committed.columns)
    assert len(computed) == len(committed)
    for col in committed.columns:
        a, b = computed[col], committed[col]
        if pd.api.types.is_numeric_dtype(b) and pd.api.types.is_numeric_dtype(a):
            np.testing.assert_allclose(a.to_numpy(float), b.to_numpy(float), rtol=1e-12,
                                       equal_nan=True, err_msg=col)  # fmt: skip
        else:
            assert _as_text(a) == _as_text(b), col


def _as_text(column: pd.Series) -> list[str]:
    """A column as text, missing values as empty strings (any dtype)."""
    return ["" if pd.isna(v) else str(v) for v in column]


def test_the_confirmation_text_is_rendered_from_its_verdicts():
    folder = PAPER / "beyond" / "confirm"
    committed = pd.read_csv(folder / "hypotheses.csv")
    _same_table(judge_run(Run.open(folder / "run")), committed)
    text = _script(folder / "write_discussion.py").render(committed)
    assert text == (folder / "discussion.md").read_text()


@pytest.mark.parametrize("folder", ["robustness", "robustness/fc_hc", "decentralised"])
def test_the_robustness_tables_are_those_of_the_rows(folder):
    here = PAPER / folder
    run = Run.open(here / "run")
    levels = [level.key for level in run.spec.faults]
    table = robustness_table(run.results, levels=levels)
    _same_table(table, pd.read_csv(here / "robustness.csv", keep_default_na=False,
                                   na_values=[""]))  # fmt: skip
    pairs = level_comparisons(run.results, "none", levels=levels)
    _same_table(pairs, pd.read_csv(here / "level_comparisons.csv", keep_default_na=False,
                                   na_values=[""]))  # fmt: skip
    if run.spec.hypotheses:
        _same_table(judge_run(run), pd.read_csv(here / "hypotheses.csv"))


def test_the_robustness_texts_are_rendered_from_their_tables():
    for path, text in _script(PAPER / "robustness" / "write_discussion.py").texts().items():
        assert text == path.read_text(), path


def test_the_decentralised_text_is_rendered_from_its_tables():
    folder = PAPER / "decentralised"
    run = Run.open(folder / "run")
    committed = pd.read_csv(folder / "hypotheses.csv")
    _same_table(judge_run(run), committed)
    table = pd.read_csv(folder / "robustness.csv")
    text = _script(folder / "write_discussion.py").render(committed, table, run.results)
    assert text == (folder / "discussion.md").read_text()


@pytest.mark.skipif(
    not (PAPER / "fleet_size" / "summary.csv").exists(),
    reason="paper/fleet_size: the report is written once the N = 300 run has finished (issue 33)",
)
def test_the_fleet_size_report_is_that_of_its_four_runs():
    folder = PAPER / "fleet_size"
    script = _script(folder / "write_report.py")
    committed = script.read_summary()
    _same_table(script.size_table(script.load()), committed)
    assert script.render(committed) == (folder / "discussion.md").read_text()
    assert script.readme(committed, script.commits()) == (folder / "README.md").read_text()


@pytest.mark.skipif(
    not (PAPER / "designer" / "confirm" / "hypotheses.csv").exists(),
    reason="paper/designer: the discussion is written once the confirmation has run (issue 33)",
)
def test_the_designer_text_is_rendered_from_its_tunes_and_verdicts():
    folder = PAPER / "designer"
    script = _script(folder / "write_discussion.py")
    tunes, committed = script.load()
    _same_table(judge_run(Run.open(folder / "confirm" / "run")), committed)
    assert script.render(tunes, committed) == (folder / "discussion.md").read_text()
