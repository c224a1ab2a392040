"""The same study computed on two machines: which rows moved, and how far Table I moved.

Two run directories of one spec (the same missions, computed under different CPU code paths,
e.g. ``NUMBA_CPU_NAME=generic OPENBLAS_CORETYPE=Sandybridge``) are compared row by row and cell
by cell:

- :func:`row_differences`: per column, the rows that differ, the largest relative change
  max |b - a| / |a| of a float column and the outcomes (booleans) that flipped;
- :func:`cell_changes`: every Table I cell of both metric definitions (the paper's text,
  ``summary.csv``; the notebooks', ``summary_paper_code.csv``) in both runs, its change, and
  whether the second run's value lies inside the first's 95 % interval
  (:func:`~safeswarm.analysis.stats.cell_interval`);
- :func:`reproducibility_report`: both as markdown, with the two provenances.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from safeswarm.analysis.paper_code import has_paper_code, paper_code_summary
from safeswarm.analysis.paper_numbers import TABLE1_COLUMNS
from safeswarm.analysis.stats import AnalysisError, cell_interval
from safeswarm.analysis.tables import markdown_table
from safeswarm.experiment import Run
from safeswarm.experiment.provenance import format_provenance, provenance_differences
from safeswarm.experiment.results_summary import summary
from safeswarm.experiment.rundir import TIMING_COLUMNS

__all__ = ["ROW_KEYS", "cell_changes", "reproducibility_report", "row_differences"]

ROW_KEYS = ["mission", "setting", "filter"]


def _paired_rows(a: pd.DataFrame, b: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Both tables without timing columns, sorted by their keys.

    AnalysisError unless they hold the same columns and the same keys.
    """
    out = []
    for rows in (a, b):
        rows = rows.drop(columns=[c for c in TIMING_COLUMNS if c in rows])
        out.append(rows.sort_values(ROW_KEYS).reset_index(drop=True))
    a, b = out
    if list(a.columns) != list(b.columns):
        raise AnalysisError("the two runs have different columns")
    if not a[ROW_KEYS].astype(str).equals(b[ROW_KEYS].astype(str)):
        raise AnalysisError("the two runs hold different missions, settings or filters")
    return a, b


def _differing(a: pd.DataFrame, b: pd.DataFrame) -> dict[str, np.ndarray]:
    """Column -> mask of the (paired, sorted) rows whose values differ (NaN equals NaN)."""
    out = {}
    for col in a.columns:
        x, y = a[col], b[col]
        if pd.api.types.is_float_dtype(x) and pd.api.types.is_float_dtype(y):
            u, v = x.to_numpy(float), y.to_numpy(float)
            differ = ~((u == v) | (np.isnan(u) & np.isnan(v)))
        else:
            differ = x.astype(str).to_numpy() != y.astype(str).to_numpy()
        if differ.any():
            out[col] = differ
    return out


def row_differences(a: pd.DataFrame, b: pd.DataFrame) -> pd.DataFrame:
    """The columns in which rows of ``b`` differ from the same rows of ``a``.

    Returns
    -------
    pandas.DataFrame
        One row per column that differs: ``column``, ``rows_differ`` (NaN equals NaN),
        ``max_rel_change`` (floats: max |b - a| / |a|, |b - a| where a = 0, inf where one
        is NaN; NaN for other columns) and ``flipped`` (booleans: rows whose value differs;
        NaN for other columns). Empty when every row is identical bit for bit.
    """
    a, b = _paired_rows(a, b)
    out = []
    for col, differ in _differing(a, b).items():
        rel = flipped = math.nan
        if pd.api.types.is_float_dtype(a[col]) and pd.api.types.is_float_dtype(b[col]):
            u, v = a[col].to_numpy(float)[differ], b[col].to_numpy(float)[differ]
            with np.errstate(divide="ignore", invalid="ignore"):
                change = np.abs(v - u) / np.where(u == 0.0, 1.0, np.abs(u))
            change[np.isnan(u) != np.isnan(v)] = np.inf
            rel = float(np.max(change))
        elif pd.api.types.is_bool_dtype(a[col]):
            flipped = float(differ.sum())
        out.append((col, int(differ.sum()), rel, flipped))
    return pd.DataFrame(out, columns=["column", "rows_differ", "max_rel_change", "flipped"])


def cell_changes(a: pd.DataFrame, b: pd.DataFrame) -> pd.DataFrame:
    """Every Table I cell of both definitions in run ``a`` and run ``b``.

    Returns
    -------
    pandas.DataFrame
        ``definition`` ("text" or "notebooks"), ``setting``, ``filter``, ``metric``, ``a``,
        ``b``, ``change`` (b - a), ``low`` and ``high`` (a's 95 % interval) and ``inside``
        (b within [low, high]; False where the interval is undefined).
    """
    a, b = _paired_rows(a, b)
    summaries = [("text", summary(a), summary(b))]
    if has_paper_code(a):
        summaries.append(("notebooks", paper_code_summary(a), paper_code_summary(b)))
    rows = []
    for definition, sa, sb in summaries:
        merged = sa.merge(sb, on=["setting", "filter"], suffixes=("", "_b"))
        for _, row in merged.iterrows():
            for metric in TABLE1_COLUMNS:
                col = metric.summary_column
                va, vb = float(row[col]), float(row[col + "_b"])
                low, high = cell_interval(row, metric)
                inside = bool(low <= vb <= high) if not math.isnan(low) else False
                rows.append((definition, row["setting"], row["filter"], col, va, vb, vb - va,
                             low, high, inside))  # fmt: skip
    columns = ["definition", "setting", "filter", "metric", "a", "b", "change", "low", "high"]
    return pd.DataFrame(rows, columns=[*columns, "inside"])


def reproducibility_report(run_a: Run, run_b: Run) -> str:
    """The comparison of two runs as Markdown.

    The two runs' provenances and what differs between them, the rows that moved
    (:func:`row_differences`) and every Table I cell (:func:`cell_changes`).
    """
    a, b = run_a.results, run_b.results
    diff = row_differences(a, b)
    cells = cell_changes(a, b)
    n_rows = len(a)
    prov = [(f"`{run_a.root.name}`", run_a.provenance), (f"`{run_b.root.name}`", run_b.provenance)]
    lines = [f"# The same study on two machines: `{run_a.root.name}` and `{run_b.root.name}`\n"]
    for name, p in prov:
        lines += [f"Provenance of {name}:\n", markdown_table(["", name], format_provenance(p))]
    if prov[0][1] is not None and prov[1][1] is not None:
        changed = provenance_differences(prov[0][1], prov[1][1])
        lines.append("What differs: " + ("; ".join(changed) or "nothing") + ".\n")
    if diff.empty:
        lines.append(f"All {n_rows} rows are identical bit for bit.\n")
    else:
        moved = int(np.logical_or.reduce(list(_differing(*_paired_rows(a, b)).values())).sum())
        lines.append(f"{moved} of {n_rows} rows differ, in {len(diff)} columns:\n")
        table = [
            (f"`{r.column}`", r.rows_differ,
             "" if math.isnan(r.max_rel_change) else f"{r.max_rel_change:.3g}",
             "" if math.isnan(r.flipped) else int(r.flipped))
            for r in diff.itertuples()
        ]  # fmt: skip
        lines.append(markdown_table(["column", "rows", "max relative change", "flipped"], table))
    same = (cells["a"] == cells["b"]) | (cells["a"].isna() & cells["b"].isna())
    moved_cells = cells[~same]
    outside = moved_cells[~moved_cells["inside"] & moved_cells["low"].notna()]
    undefined = int(moved_cells["low"].isna().sum())
    lines.append(
        f"Table I: {len(moved_cells)} of {len(cells)} cells (both definitions) changed; "
        f"{len(outside)} of them lie outside the first run's 95 % interval"
        + (f" ({undefined} have no interval, n < 2)" if undefined else "")
        + ".\n"
    )
    if not moved_cells.empty:
        cell_rows = [
            (r.definition, r.setting, r.filter, r.metric, f"{r.a:.6g}", f"{r.b:.6g}",
             f"{r.change:+.3g}", f"[{r.low:.4g}, {r.high:.4g}]", "yes" if r.inside else "no")
            for r in moved_cells.itertuples()
        ]  # fmt: skip
        header = ["definition", "setting", "filter", "cell", "first", "second", "change",
                  "first's 95 % interval", "inside"]  # fmt: skip
        lines.append(markdown_table(header, cell_rows))
    return "\n".join(lines)
