"""The results table of a study.

One row per mission x setting (x fault level) x filter, fixed columns.

The column order and dtypes come from the metric registry
(:data:`safeswarm.evaluation.metrics.METRICS`), so that parts written by any run, failed rows
included, concatenate into one table.
"""

from __future__ import annotations

import pandas as pd

from safeswarm.evaluation.metrics import METRICS
from safeswarm.evaluation.paper_code import PREFIX as PAPER_CODE_PREFIX

__all__ = ["ERROR_COLUMNS", "FAULT_COLUMN", "KEY_COLUMNS", "TIMING_COLUMNS", "normalise_results"]

KEY_COLUMNS: tuple[str, ...] = ("mission", "setting", "filter")
#: Key column of a study with fault levels (between setting and filter); absent otherwise.
FAULT_COLUMN = "fault"
#: Wall-clock columns: the only ones that differ between two runs of the same spec.
TIMING_COLUMNS: tuple[str, ...] = ("hj_seconds", "sim_seconds", "filter_ms_per_step")
ERROR_COLUMNS: tuple[str, ...] = ("error", "error_where")
_INT_COLUMNS = {"mission", *(c for c, m in METRICS.items() if m.kind == "count")}
_BOOL_COLUMNS = {c for c, m in METRICS.items() if m.kind == "indicator"}
# the original code's variant of a metric (safeswarm.evaluation.paper_code) has its dtype
_BOOL_COLUMNS |= {PAPER_CODE_PREFIX + c for c in _BOOL_COLUMNS}
_STR_COLUMNS = {"setting", FAULT_COLUMN, "filter", *ERROR_COLUMNS}


def normalise_results(df: pd.DataFrame) -> pd.DataFrame:
    """Results with fixed column order and dtypes (whatever rows failed or were concatenated).

    Order: mission, setting, fault (studies with fault levels), filter; the columns of the
    registry :data:`safeswarm.evaluation.metrics.METRICS` in its order (timing columns excepted);
    further metric columns sorted by name; the timing columns; error, error_where. Dtypes (from the
    registry's kinds): nullable boolean for indicators (and their ``paper_code_`` variants),
    nullable Int64 for counts and the mission index, str for keys and errors, float64
    otherwise.
    """
    registered = tuple(c for c in METRICS if c not in TIMING_COLUMNS)
    keys = ("mission", "setting", FAULT_COLUMN, "filter")
    first = [c for c in keys + registered if c in df]
    last = [c for c in TIMING_COLUMNS + ERROR_COLUMNS if c in df]
    middle = sorted(set(df.columns) - set(first) - set(last))
    df = df[first + middle + last].copy()
    for col in df.columns:
        if col in _BOOL_COLUMNS:  # parts may hold bool, 0/1 floats or NaN: all bool-like
            df[col] = pd.array([pd.NA if pd.isna(v) else bool(v) for v in df[col]], dtype="boolean")
        elif col in _INT_COLUMNS:
            df[col] = df[col].astype("Int64")
        elif col in _STR_COLUMNS:
            df[col] = df[col].fillna("").astype(str)
        else:
            df[col] = df[col].astype("float64")
    return df.reset_index(drop=True)
