"""The per-(setting, filter) summary of a results frame, and a text rendering of it.

:func:`summary` is the one summary of a study: every table of the package and of
``analysis`` (the ``safeswarm compare`` table, ``summary.csv``, Table I, the sweep table)
is built from it, with the columns, scales and headers of the metric registry
:data:`safeswarm.evaluation.metrics.METRICS`.

Convention: rates (means of indicator columns) are fractions of runs; every other value is
in the registry's display unit (stored value x :attr:`~safeswarm.evaluation.metrics.Metric.scale`,
e.g. d_min(T) in km), and summary columns of a converted metric carry that unit in their
name (``dmin_target_km_mean``). Percent is only a way of printing a fraction.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import pandas as pd

from safeswarm.evaluation.metrics import METRICS, Metric
from safeswarm.experiment.rundir.results import FAULT_COLUMN

__all__ = [
    "SUMMARY_COLUMNS",
    "SUMMARY_METRICS",
    "format_summary",
    "ok_runs",
    "summary",
]

#: The metrics of :func:`summary`, in its column order (the paper's Table I first).
SUMMARY_METRICS: tuple[Metric, ...] = tuple(
    METRICS[c]
    for c in (
        "collision",
        "disconnection",
        "ipm",
        "lambda2_min",
        "dmin_target",
        "reached_fraction",
        "mean_interference",
        "failure_rate",
        "filter_ms_per_step",
        "energy_holds_fraction",
        "energy_implication_ok_fraction",
        "energy_predicted_steps_fraction",
        "energy_predicted_decreased_fraction",
        "energy_steps_decreased_fraction",
    )
)

#: Columns of :func:`summary` (those of optional metrics only when the results have them).
SUMMARY_COLUMNS: tuple[str, ...] = (
    "setting",
    "filter",
    "n_missions",
    "n_failed",
    *(
        c
        for m in SUMMARY_METRICS
        for c in ((m.summary_column, m.sem_column) if m.test else (m.summary_column,))
    ),
)


def ok_runs(results: pd.DataFrame) -> pd.DataFrame:
    """The rows of runs that succeeded (empty or missing ``error``)."""
    if "error" not in results:
        return results
    return results[results["error"].fillna("").astype(str) == ""]


def _mean(values: pd.Series) -> float:
    """Mean of the values present (a rate r = k / n for indicators)."""
    return values.astype(float).mean()


def _rate_sem(values: pd.Series) -> float:
    """Binomial standard error sqrt(r (1 - r) / n) of the rate r of the n values present."""
    present = values.dropna().astype(float)
    n, r = len(present), present.mean()
    return math.sqrt(r * (1 - r) / n) if n else math.nan


def _sem(values: pd.Series) -> float:
    """Standard error s / sqrt(n) of the mean of the n values present.

    s: sample standard deviation, ddof=1; NaN for n < 2.
    """
    present = values.dropna().astype(float)
    n = len(present)
    return float(present.std(ddof=1) / math.sqrt(n)) if n >= 2 else math.nan


def summary(results: pd.DataFrame) -> pd.DataFrame:
    """One row per (setting, filter) in order of first appearance, columns :data:`SUMMARY_COLUMNS`.

    Per (setting, fault, filter), with a ``fault`` column after ``setting``, for the rows of a study
    with fault levels (column ``fault``).

    ``n_missions`` counts the successful runs (empty ``error``), ``n_failed`` the others;
    every statistic is over the successful runs, missing values left out. For each metric
    of :data:`SUMMARY_METRICS`: an indicator's rate r = k / n as a fraction, with the
    binomial standard error sqrt(r (1 - r) / n); any other metric's mean in its display
    unit (x :attr:`~safeswarm.evaluation.metrics.Metric.scale`), with, for a tested metric, the
    standard error s / sqrt(n) (sample standard deviation, ddof=1; NaN for n < 2). A
    metric missing from ``results`` gives NaN columns, an optional one no columns.

    Parameters
    ----------
    results : pandas.DataFrame
        Rows of :func:`~safeswarm.experiment.run_study` (``results.parquet``).
    """
    keys = ["setting", FAULT_COLUMN, "filter"] if FAULT_COLUMN in results else ["setting", "filter"]
    index = pd.MultiIndex.from_frame(results[keys].drop_duplicates())
    ok = ok_runs(results)
    grouped = ok.groupby(keys, sort=False)
    n_ok = grouped.size().reindex(index).fillna(0).astype(int)
    out = pd.DataFrame(index=index)
    out["n_missions"] = n_ok
    out["n_failed"] = results.groupby(keys, sort=False).size().reindex(index) - n_ok

    def per_group(column: str, fn: Callable[[pd.Series], float]) -> pd.Series:
        if column not in ok:
            return pd.Series(math.nan, index=index)
        return grouped[column].apply(fn).reindex(index).astype(float)

    for m in SUMMARY_METRICS:
        if m.optional and m.column not in results:
            continue
        out[m.summary_column] = m.to_display(per_group(m.column, _mean))
        if m.test is not None:
            spread = _rate_sem if m.kind == "indicator" else _sem
            out[m.sem_column] = m.to_display(per_group(m.column, spread))
    return out.reset_index()


def format_summary(table: pd.DataFrame) -> str:
    """Plain-text rendering of :func:`summary`: one block per setting (and fault level).

    Columns: ``runs`` (all runs), ``errors`` (failed runs), then every metric with a
    :attr:`~safeswarm.evaluation.metrics.Metric.header`, fractions of ``percent`` metrics in
    percent, each to its ``digits`` significant digits. A rate (an indicator metric) has its
    95 % Wilson interval beside it in brackets, in percent (k = rate x n of the n successful
    runs; :func:`statsmodels.stats.proportion.proportion_confint`), so that a difference
    between two small samples is read with its uncertainty.
    """
    from statsmodels.stats.proportion import proportion_confint  # only the printout needs it

    metrics = [m for m in SUMMARY_METRICS if m.header and m.summary_column in table]
    heads = ["runs", "errors", *(m.header for m in metrics)]
    first = max([len("filter"), *map(len, table["filter"])])

    def texts(row: pd.Series) -> list[str]:
        n = int(row["n_missions"])
        out = [str(n + int(row["n_failed"])), str(int(row["n_failed"]))]
        for m in metrics:
            value = m.printed(row[m.summary_column])
            if pd.isna(value):
                out.append("-")
                continue
            text = f"{value:.{m.digits}g}"
            if m.kind == "indicator" and n > 0:
                k = round(float(row[m.summary_column]) * n)
                low, high = proportion_confint(k, n, alpha=0.05, method="wilson")
                text += f" [{100 * low:.0f}, {100 * high:.0f}]"
            out.append(text)
        return out

    cells = {i: texts(row) for i, row in table.iterrows()}
    widths = [max(len(h), 7, *(len(c[j]) for c in cells.values())) for j, h in enumerate(heads)]

    lines = []
    blocks = ["setting", FAULT_COLUMN] if FAULT_COLUMN in table else ["setting"]
    for key, block in table.groupby(blocks, sort=False):
        setting, *fault = key
        lines.append(f"{setting.upper()}" + "".join(f", fault {f}" for f in fault))
        lines.append(
            "  ".join(
                [f"{'filter':<{first}}"] + [f"{h:>{w}}" for h, w in zip(heads, widths, strict=True)]
            )
        )
        for i, row in block.iterrows():
            line = [f"{row['filter']:<{first}}"]
            line += [f"{c:>{w}}" for c, w in zip(cells[i], widths, strict=True)]
            lines.append("  ".join(line))
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"
