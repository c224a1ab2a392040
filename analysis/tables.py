"""The per-(setting, filter) summary and Table I beside the paper's, in Markdown and LaTeX.

:func:`summary` extends :func:`safeswarm.experiment.table.summary_table` (rates as fractions,
standard errors, the energy-check columns when present) into the flat table written as
``summary.csv``. :func:`table1_markdown` and :func:`table1_latex` render the paper's Table I
for our run with the paper's published numbers beside: per setting, the best value of each
column in bold (no bold where every row ties), and ``*`` on the significantly better filter
of the compared pair (from :func:`analysis.stats.compare_filters`), as the paper marks
LISIC against RC.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from analysis.paper_numbers import (
    PAPER_LABELS,
    PAPER_N_MISSIONS,
    PAPER_SIGNIFICANT,
    TABLE1_METRICS,
    paper_table,
)
from analysis.stats import METRICS, ok_runs, significance_marks
from safeswarm.experiment.table import summary_table

__all__ = [
    "SETTING_TITLES",
    "SUMMARY_COLUMNS",
    "TABLE1_COLUMNS",
    "Table1Column",
    "format_value",
    "summary",
    "table1_latex",
    "table1_markdown",
]

#: Setting -> one-line description (the paper's block titles).
SETTING_TITLES: dict[str, str] = {
    "hc-hc": "HC-HC: the planner plans on the true currents",
    "fc-hc": "FC-HC: the planner plans on forecasts",
}

#: Columns of :func:`summary` (energy columns only when the results have them).
SUMMARY_COLUMNS: tuple[str, ...] = (
    "setting",
    "filter",
    "n_missions",
    "n_failed",
    "collision_rate",
    "collision_rate_sem",
    "disconnection_rate",
    "disconnection_rate_sem",
    "ipm_mean",
    "ipm_sem",
    "lambda2_min_mean",
    "lambda2_min_sem",
    "dmin_target_km_mean",
    "dmin_target_km_sem",
    "reached_fraction_mean",
    "interference_mean",
    "failure_rate_mean",
    "filter_ms_per_step_mean",
    "energy_holds_fraction_mean",
    "energy_implication_ok_fraction_mean",
)

#: Optional results columns -> summary column of their mean.
_OPTIONAL_MEANS = {
    "energy_holds_fraction": "energy_holds_fraction_mean",
    "energy_implication_ok_fraction": "energy_implication_ok_fraction_mean",
}


@dataclass(frozen=True)
class Table1Column:
    """A column of Table I: summary column, tested metric, headers and number format."""

    summary: str
    metric: str
    markdown: str
    latex: str
    kind: str  # "rate" (shown in %), "number" (3 significant digits) or "km"


TABLE1_COLUMNS: tuple[Table1Column, ...] = (
    Table1Column("collision_rate", "collision", "Coll. ↓", r"Coll. $\downarrow$", "rate"),
    Table1Column(
        "disconnection_rate", "disconnection", "Disconn. ↓", r"Disconn. $\downarrow$", "rate"
    ),
    Table1Column("ipm_mean", "ipm", "μ(IPM) ↓", r"$\mu(\textsc{IPM}) \downarrow$", "number"),
    Table1Column(
        "lambda2_min_mean",
        "lambda2_min",
        "μ(λ2_min) ↑",
        r"$\mu(\lambda_2^{min}) \uparrow$",
        "number",
    ),
    Table1Column(
        "dmin_target_km_mean",
        "dmin_target",
        "μ(d_min(T)) ↓",
        r"$\mu(d_{min}(\mathcal{T})) \downarrow$ [km]",
        "km",
    ),
)


def summary(results: pd.DataFrame) -> pd.DataFrame:
    """One row per (setting, filter), columns :data:`SUMMARY_COLUMNS`.

    Over the successful runs (empty ``error``): ``n_missions`` of them (``n_failed`` the
    others); collision and disconnection rates as fractions with the binomial standard
    error sqrt(r (1 - r) / n); means of IPM [vessels], lambda2_min [-] and d_min(T) [km]
    with standard errors s / sqrt(n) (sample standard deviation, ddof=1; NaN for n < 2);
    means of the reached fraction, interference, filter failure rate, filter time per
    step [ms] and, when the results have them, of ``energy_holds_fraction`` and
    ``energy_implication_ok_fraction``.

    Parameters
    ----------
    results : pandas.DataFrame
        Rows of :func:`~safeswarm.experiment.run_study` (``results.parquet``).
    """
    base = summary_table(results)
    out = pd.DataFrame(index=base.index)
    out["n_missions"] = (base["runs"] - base["errors"]).astype(int)
    out["n_failed"] = base["errors"].astype(int)
    ok = ok_runs(results)
    grouped = ok.groupby(["setting", "filter"], sort=False)

    def per_group(fn: Callable[[pd.Series], float], column: str) -> pd.Series:
        if column not in ok:
            return pd.Series(math.nan, index=base.index)
        return grouped[column].apply(lambda s: fn(s.dropna().astype(float))).reindex(base.index)

    def rate_sem(s: pd.Series) -> float:
        n = len(s)
        return math.sqrt(s.mean() * (1 - s.mean()) / n) if n else math.nan

    def sem(s: pd.Series) -> float:
        return float(s.std(ddof=1) / math.sqrt(len(s))) if len(s) >= 2 else math.nan

    out["collision_rate"] = base["collision_pct"] / 100
    out["collision_rate_sem"] = per_group(rate_sem, "collision")
    out["disconnection_rate"] = base["disconnection_pct"] / 100
    out["disconnection_rate_sem"] = per_group(rate_sem, "disconnection")
    out["ipm_mean"] = base["ipm_mean"]
    out["ipm_sem"] = per_group(sem, "ipm")
    out["lambda2_min_mean"] = base["lambda2_min_mean"]
    out["lambda2_min_sem"] = per_group(sem, "lambda2_min")
    out["dmin_target_km_mean"] = base["dmin_target_km_mean"]
    out["dmin_target_km_sem"] = per_group(sem, "dmin_target") / 1000
    out["reached_fraction_mean"] = base["reached_pct"] / 100
    out["interference_mean"] = base["interference_mean"]
    out["failure_rate_mean"] = base["failure_rate"]
    out["filter_ms_per_step_mean"] = base["filter_ms_per_step"]
    for column, name in _OPTIONAL_MEANS.items():
        if column in results:
            out[name] = per_group(lambda s: float(s.mean()) if len(s) else math.nan, column)
    out = out.reset_index()
    return out[[c for c in SUMMARY_COLUMNS if c in out]]


def format_value(value: float, kind: str, *, latex: bool = False) -> str:
    """A Table I number: rates in percent (1 decimal), d_min in km (2 decimals), other
    numbers with 2 decimals (2 significant digits below 0.1, as the paper's 0.043); NaN as
    an em dash. LaTeX: escaped percent sign, no unit on km (the header has it)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—" if not latex else "---"
    if kind == "rate":
        return f"{100 * value:.1f}" + (r"\%" if latex else " %")
    if kind == "km":
        return f"{value:.2f}" + ("" if latex else " km")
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
    kind: str
    bold: bool = False
    star: bool = False

    def markdown(self) -> str:
        text = format_value(self.value, self.kind)
        if self.bold:
            text = f"**{text}**"
        return text + ("\\*" if self.star else "")

    def latex(self) -> str:
        text = format_value(self.value, self.kind, latex=True)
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


def _rows(summary_df: pd.DataFrame, stats: pd.DataFrame | None) -> list[_Row]:
    """Table I cells, per setting: our filters, then paper filters missing from the run."""
    paper = paper_table().set_index(["setting", "filter"])
    marks = {
        (s, f, next(c.summary for c in TABLE1_COLUMNS if c.metric == m))
        for s, f, m in significance_marks(stats)
    }
    rows: list[_Row] = []
    for setting in dict.fromkeys(summary_df["setting"]):
        ours = summary_df[summary_df["setting"] == setting].set_index("filter")
        missing = [f for s, f in paper.index if s == setting and f not in ours.index]
        filters = [*ours.index, *missing]
        ours = ours.reindex(filters)
        here = paper[paper.index.get_level_values("setting") == setting].droplevel("setting")
        theirs = here.reindex(filters)[list(TABLE1_METRICS)].astype(float)
        bold_ours = {
            c.summary: _bold_mask(ours[c.summary], METRICS[c.metric].lower_is_better)
            for c in TABLE1_COLUMNS
        }
        bold_paper = {
            c.summary: _bold_mask(theirs[c.summary], METRICS[c.metric].lower_is_better)
            for c in TABLE1_COLUMNS
        }
        for f in filters:
            n_ok, n_failed = ours.at[f, "n_missions"], ours.at[f, "n_failed"]
            rows.append(
                _Row(
                    setting,
                    f,
                    None if pd.isna(n_ok) else int(n_ok),
                    0 if pd.isna(n_failed) else int(n_failed),
                    tuple(
                        _Cell(
                            float(ours.at[f, c.summary]),
                            c.kind,
                            bool(bold_ours[c.summary][f]),
                            (setting, f, c.summary) in marks,
                        )
                        for c in TABLE1_COLUMNS
                    ),
                    tuple(
                        _Cell(
                            float(theirs.at[f, c.summary]),
                            c.kind,
                            bool(bold_paper[c.summary][f]),
                            (setting, f, c.summary) in PAPER_SIGNIFICANT,
                        )
                        for c in TABLE1_COLUMNS
                    ),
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
        Output of :func:`analysis.stats.compare_filters`; gives our ``*`` marks.
    """
    heads = ["setting", "filter", "paper", "n"]
    for c in TABLE1_COLUMNS:
        heads += [f"{c.markdown} ours", f"{c.markdown} paper"]
    lines = ["| " + " | ".join(heads) + " |", "|" + "|".join(["---"] * 4 + ["---:"] * 10) + "|"]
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
    """Table I as a LaTeX ``table`` float (booktabs), ours beside the paper's.

    The fragment needs ``\\usepackage{booktabs}`` and compiles with ``\\input``.

    Parameters
    ----------
    summary_df : pandas.DataFrame
        Output of :func:`summary`.
    stats : pandas.DataFrame, optional
        Output of :func:`analysis.stats.compare_filters`; gives our ``*`` marks.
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
