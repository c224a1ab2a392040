"""The per-(setting, filter) summary and Table I beside the paper's, in Markdown and LaTeX.

:func:`summary` (:func:`safeswarm.experiment.results_summary.summary`, re-exported) is the flat
table written as ``summary.csv``. :func:`table1_markdown` and :func:`table1_latex` render
the paper's Table I for our run with the paper's published numbers beside: per setting, the
best value of each column in bold (no bold where every row ties), and ``*`` on the
significantly better filter of the compared pair (from
:func:`safeswarm.analysis.stats.compare_filters`), as the paper marks LISIC against RC. Columns,
headers, number formats and the direction of "better" come from the metric registry
(:data:`TABLE1_COLUMNS`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from collections.abc import Set as AbstractSet
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from safeswarm.analysis.paper_numbers import (
    PAPER_LABELS,
    PAPER_N_MISSIONS,
    PAPER_SIGNIFICANT,
    TABLE1_COLUMNS,
    TABLE1_METRICS,
    paper_table,
)
from safeswarm.analysis.stats import TESTED_METRICS, significance_marks
from safeswarm.evaluation.metrics import Metric
from safeswarm.experiment.results_summary import SUMMARY_COLUMNS, summary

__all__ = [
    "SETTING_TITLES",
    "SUMMARY_COLUMNS",
    "TABLE1_COLUMNS",
    "format_value",
    "markdown_table",
    "summary",
    "table1_latex",
    "table1_markdown",
]

#: Setting -> one-line description (the paper's block titles).
SETTING_TITLES: dict[str, str] = {
    "hc-hc": "HC-HC: the planner plans on the true currents",
    "fc-hc": "FC-HC: the planner plans on forecasts",
}


def format_value(value: float, metric: Metric, *, latex: bool = False) -> str:
    """A summary value of ``metric`` in Table I style; NaN as an em dash.

    Percent metrics in percent (1 decimal); a metric with a display unit (d_min(T) in km)
    with 2 decimals and, in Markdown, its unit (LaTeX: the header has it); other numbers
    with 2 decimals (2 significant digits below 0.1, as the paper's 0.043). LaTeX escapes
    the percent sign.
    """
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—" if not latex else "---"
    if metric.percent:
        return f"{metric.printed(value):.1f}" + (r"\%" if latex else " %")
    if metric.display_unit:
        return f"{value:.2f}" + ("" if latex else f" {metric.display_unit}")
    return f"{value:.2f}" if value == 0 or abs(value) >= 0.1 else f"{value:.2g}"


def _bold_mask(values: pd.Series, lower_is_better: bool) -> pd.Series:
    """True where a value equals the best of its column, unless all (finite) values tie."""
    finite = values.dropna()
    if len(finite) < 2 or np.allclose(finite, finite.iloc[0], rtol=1e-12, atol=0):
        return pd.Series(False, index=values.index)
    best = finite.min() if lower_is_better else finite.max()
    return values.notna() & np.isclose(values.fillna(best + 1), best, rtol=1e-12, atol=0)


@dataclass(frozen=True)
class _Cell:
    value: float
    metric: Metric
    bold: bool = False
    star: bool = False

    def markdown(self) -> str:
        text = format_value(self.value, self.metric)
        if self.bold:
            text = f"**{text}**"
        return text + ("\\*" if self.star else "")

    def latex(self) -> str:
        text = format_value(self.value, self.metric, latex=True)
        if self.bold:
            text = rf"\textbf{{{text}}}"
        return text + ("$^{*}$" if self.star else "")


@dataclass(frozen=True)
class _Row:
    setting: str
    filter: str
    n_ok: int | None  # None: the filter is not in the run
    n_failed: int
    ours: tuple[_Cell, ...]
    paper: tuple[_Cell, ...]

    def n_text(self, *, failed: bool = True) -> str:
        if self.n_ok is None:
            return "—"
        return f"{self.n_ok}" + (f" ({self.n_failed} failed)" if failed and self.n_failed else "")


def _cells(
    table: pd.DataFrame, setting: str, marked: AbstractSet[tuple[str, str, str]]
) -> dict[str, tuple[_Cell, ...]]:
    """Filter -> its Table I cells of one setting's ``table`` (indexed by filter).

    Bold on the best of each column and ``*`` where (setting, filter, summary column) is marked.
    """
    bold = {
        c.summary_column: _bold_mask(table[c.summary_column], c.lower_is_better)
        for c in TABLE1_COLUMNS
    }
    return {
        f: tuple(
            _Cell(
                float(table.at[f, c.summary_column]),
                c,
                bool(bold[c.summary_column][f]),
                (setting, f, c.summary_column) in marked,
            )
            for c in TABLE1_COLUMNS
        )
        for f in table.index
    }


def _rows(summary_df: pd.DataFrame, stats: pd.DataFrame | None) -> list[_Row]:
    """Table I cells, per setting: our filters, then paper filters missing from the run."""
    paper = paper_table().set_index(["setting", "filter"])
    marks = {(s, f, TESTED_METRICS[m].summary_column) for s, f, m in significance_marks(stats)}
    rows: list[_Row] = []
    for setting in dict.fromkeys(summary_df["setting"]):
        ours = summary_df[summary_df["setting"] == setting].set_index("filter")
        missing = [f for s, f in paper.index if s == setting and f not in ours.index]
        filters = [*ours.index, *missing]
        ours = ours.reindex(filters)
        here = paper[paper.index.get_level_values("setting") == setting].droplevel("setting")
        theirs = here.reindex(filters)[list(TABLE1_METRICS)].astype(float)
        cells_ours = _cells(ours, setting, marks)
        cells_paper = _cells(theirs, setting, PAPER_SIGNIFICANT)
        for f in filters:
            n_ok, n_failed = ours.at[f, "n_missions"], ours.at[f, "n_failed"]
            rows.append(
                _Row(
                    setting,
                    f,
                    None if pd.isna(n_ok) else int(n_ok),
                    0 if pd.isna(n_failed) else int(n_failed),
                    cells_ours[f],
                    cells_paper[f],
                )
            )
    return rows


def _pair_text(stats: pd.DataFrame | None) -> str:
    if stats is None or stats.empty:
        return "no test run on our numbers"
    row = stats.iloc[0]
    return (
        f"{row.filter_a} against {row.filter_b}, one-sided, alpha = {row.alpha:g} "
        "(z test of proportions for the rates, Welch t test for the means)"
    )


def table1_markdown(summary_df: pd.DataFrame, stats: pd.DataFrame | None = None) -> str:
    """Table I as a GitHub Markdown table, ours beside the paper's, with a legend.

    Parameters
    ----------
    summary_df : pandas.DataFrame
        Output of :func:`summary`.
    stats : pandas.DataFrame, optional
        Output of :func:`safeswarm.analysis.stats.compare_filters`; gives our ``*`` marks.
    """
    heads = ["setting", "filter", "paper", "n"]
    for c in TABLE1_COLUMNS:
        heads += [f"{c.markdown} ours", f"{c.markdown} paper"]
    align = ["---"] * 4 + ["---:"] * (2 * len(TABLE1_COLUMNS))
    lines = ["| " + " | ".join(heads) + " |", "|" + "|".join(align) + "|"]
    for row in _rows(summary_df, stats):
        cells = [
            row.setting.upper(),
            f"`{row.filter}`",
            PAPER_LABELS.get(row.filter, "—"),
            row.n_text(),
        ]
        for ours, theirs in zip(row.ours, row.paper, strict=True):
            paper_text = theirs.markdown() if row.filter in PAPER_LABELS else "—"
            cells += [ours.markdown(), paper_text]
        lines.append("| " + " | ".join(cells) + " |")
    legend = (
        f"n: successful missions per setting and filter (paper: {PAPER_N_MISSIONS}). "
        "Rates in percent; d_min(T) in km. **Bold**: best value of the column in the setting "
        "(ours among our filters, paper among its three; none where all tie). "
        f"\\*: significantly better of the compared pair ({_pair_text(stats)}; "
        "paper: LISIC against RC)."
    )
    return "\n".join(lines) + "\n\n" + legend + "\n"


def _tex_escape(text: str) -> str:
    return text.replace("\\", r"\textbackslash{}").replace("_", r"\_").replace("%", r"\%")


def table1_latex(summary_df: pd.DataFrame, stats: pd.DataFrame | None = None) -> str:
    r"""Table I as a LaTeX ``table`` float (booktabs), ours beside the paper's.

    The fragment needs ``\usepackage{booktabs}`` and compiles with ``\input``.

    Parameters
    ----------
    summary_df, stats : pandas.DataFrame
        As for :func:`table1_markdown`: the output of :func:`summary` and, optionally, of
        :func:`safeswarm.analysis.stats.compare_filters` (our ``*`` marks).
    """
    ncol = 2 + 2 * len(TABLE1_COLUMNS)
    rows = _rows(summary_df, stats)
    n_failed = sum(r.n_failed for r in rows)
    lines = [
        r"\begin{table}[htb]",
        r"\centering",
        r"\footnotesize",
        r"\setlength{\tabcolsep}{2pt}",
        r"\begin{tabular}{l" + "r" * (ncol - 1) + "}",
        r"\toprule",
        " & & "
        + " & ".join(rf"\multicolumn{{2}}{{c}}{{{c.latex}}}" for c in TABLE1_COLUMNS)
        + r" \\",
        " ".join(rf"\cmidrule(lr){{{3 + 2 * i}-{4 + 2 * i}}}" for i in range(len(TABLE1_COLUMNS))),
        r"Filter & $n$ & " + " & ".join(["ours & paper"] * len(TABLE1_COLUMNS)) + r" \\",
    ]
    current = None
    for row in rows:
        if row.setting != current:
            current = row.setting
            title = _tex_escape(SETTING_TITLES.get(row.setting, row.setting.upper()))
            lines += [r"\midrule", rf"\multicolumn{{{ncol}}}{{l}}{{{title}}} \\", r"\midrule"]
        name = PAPER_LABELS.get(row.filter) or rf"\texttt{{{_tex_escape(row.filter)}}}"
        cells = [name, "---" if row.n_ok is None else str(row.n_ok)]
        for ours, theirs in zip(row.ours, row.paper, strict=True):
            cells += [ours.latex(), theirs.latex() if row.filter in PAPER_LABELS else "---"]
        lines.append(" & ".join(cells) + r" \\")
    caption = _tex_escape(
        f"Our results beside the paper's Table I (B: passthrough, RC: reactive). "
        f"n: successful missions (paper: {PAPER_N_MISSIONS})"
        + (f"; {n_failed} failed runs are left out" if n_failed else "")
        + ". Bold: best of the column in the setting. "
        f"*: significantly better of the compared pair ({_pair_text(stats)}; paper: LISIC "
        "against RC)."
    )
    lines += [
        r"\bottomrule",
        r"\end{tabular}",
        rf"\caption{{\small {caption}}}",
        r"\label{tab:results-reproduced}",
        r"\end{table}",
    ]
    return "\n".join(lines) + "\n"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A Markdown table of ``header`` and ``rows``, ending in a newline.

    Cells as ``str``, "|" escaped, newlines as spaces.
    """

    def cell(x: Any) -> str:
        return str(x).replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(map(cell, header)) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(map(cell, r)) + " |" for r in rows]
    return "\n".join(lines) + "\n"
