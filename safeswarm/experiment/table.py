"""The paper's results table (Table III) from a results frame, and a text rendering of it."""

from __future__ import annotations

import pandas as pd

__all__ = ["SUMMARY_HEADERS", "format_summary", "summary_table"]

#: Column of :func:`summary_table` -> header of :func:`format_summary`.
SUMMARY_HEADERS: dict[str, str] = {
    "runs": "runs",
    "errors": "errors",
    "collision_pct": "coll. %",
    "disconnection_pct": "disconn. %",
    "ipm_mean": "mean IPM",
    "lambda2_min_mean": "mean l2_min",
    "dmin_target_km_mean": "mean d_min km",
    "reached_pct": "reached %",
    "interference_mean": "interf.",
    "failure_rate": "fail rate",
    "filter_ms_per_step": "ms/step",
}


def summary_table(results: pd.DataFrame) -> pd.DataFrame:
    """One row per (setting, filter), in order of first appearance.

    Over the runs without error: collision and disconnection rates [%] (mean of the
    indicators x 100), means of IPM [vessels], lambda2_min [-], d_min(T) [km]
    (``dmin_target`` / 1000), reached fraction [%], mean interference [-], filter failure
    rate (mean over runs of the fraction of FAILED vessel-steps) and filter time per step
    [ms]. ``runs`` counts all rows, ``errors`` the rows whose run raised.

    Parameters
    ----------
    results : pandas.DataFrame
        Rows of :func:`~safeswarm.experiment.run_study` (or ``results.parquet``).
    """
    ok = results[results["error"].fillna("") == ""]
    keys = ["setting", "filter"]
    order = results[keys].drop_duplicates()
    index = pd.MultiIndex.from_frame(order)
    grouped = ok.groupby(keys, sort=False)
    table = pd.DataFrame(index=index)
    table["runs"] = results.groupby(keys, sort=False).size().reindex(index)
    table["errors"] = table["runs"] - grouped.size().reindex(index).fillna(0).astype(int)

    def mean(column: str, scale: float = 1.0) -> pd.Series:
        if column not in ok:
            return pd.Series(float("nan"), index=index)
        return grouped[column].apply(lambda s: s.astype(float).mean() * scale).reindex(index)

    table["collision_pct"] = mean("collision", 100.0)
    table["disconnection_pct"] = mean("disconnection", 100.0)
    table["ipm_mean"] = mean("ipm")
    table["lambda2_min_mean"] = mean("lambda2_min")
    table["dmin_target_km_mean"] = mean("dmin_target", 1e-3)
    table["reached_pct"] = mean("reached_fraction", 100.0)
    table["interference_mean"] = mean("mean_interference")
    table["failure_rate"] = mean("failure_rate")
    table["filter_ms_per_step"] = mean("filter_ms_per_step")
    return table


def format_summary(table: pd.DataFrame) -> str:
    """Plain-text rendering of :func:`summary_table`: one block per setting."""
    cols = [c for c in SUMMARY_HEADERS if c in table]
    heads = [SUMMARY_HEADERS[c] for c in cols]
    names = table.index.get_level_values("filter")
    first = max([len("filter"), *map(len, names)])
    widths = [max(len(h), 7) for h in heads]

    def cell(value: float, width: int, column: str) -> str:
        if pd.isna(value):
            return f"{'-':>{width}}"
        if column in ("runs", "errors"):
            return f"{int(value):>{width}d}"
        return f"{value:>{width}.3g}" if column != "failure_rate" else f"{value:>{width}.2g}"

    lines = []
    for setting, block in table.groupby(level="setting", sort=False):
        lines.append(f"{setting.upper()}")
        lines.append(
            "  ".join(
                [f"{'filter':<{first}}"] + [f"{h:>{w}}" for h, w in zip(heads, widths, strict=True)]
            )
        )
        for (_, name), row in block.iterrows():
            values = [cell(row[c], w, c) for c, w in zip(cols, widths, strict=True)]
            lines.append("  ".join([f"{name:<{first}}", *values]))
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"
