"""The summary of the original code's Table I metrics: ``summary_paper_code.csv``.

Study rows carry, beside the paper's text definitions, the metrics as the authors' code
computed them (:func:`safeswarm.evaluation.paper_code.evaluate_paper_code`, columns
``paper_code_<metric>``). :func:`paper_code_summary` builds from them a table with the
columns of :func:`safeswarm.analysis.tables.summary`, after the mission filter of the authors'
inspect notebook
(``scripts/nicolas/scripts_for_exp_runs/c3_multi_ag/inspect_metrics_from_csv.ipynb`` of
MariusWiggert/OceanPlatformControl, branch ``multi_agent``):

1. Common missions (its cells "Make sure we have the (same) indices"): per setting, a
   mission counts only if every filter of the setting has a successful run of it with a
   defined lambda2 (the notebook read one CSV per controller, holding the runs that finished
   and whose Fiedler values could be computed, and kept the missions in all of them). Failed
   runs stay in the table and are counted in ``n_failed``, as in the normal summary.
2. HC-HC feasibility ("Drop infeasible missions on HC"): in the ``hc-hc`` setting every run of
   a mission is dropped where the baseline B (``passthrough``) did not bring every vessel to
   the target (``Reaching_target`` < 1, here ``paper_code_reached_fraction`` < 1). A mission
   without a successful baseline run is dropped by rule 1; without a baseline filter in the
   run no HC-HC mission is kept. Nothing is dropped in FC-HC.
3. ``get_metrics_summary``: mean lambda2_min is the mean of |fiedler_min| (the signed value is
   stored per run); the rates and other means are those of
   :func:`safeswarm.analysis.tables.summary`.

Columns of the summary not in :data:`safeswarm.evaluation.paper_code.KEYS` (interference,
failure rate, filter time, energy checks) keep the runs' normal values, over the same kept
missions.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from safeswarm.analysis.tables import SUMMARY_COLUMNS, summary
from safeswarm.evaluation.paper_code import KEYS, PREFIX
from safeswarm.experiment.results_summary import ok_runs

__all__ = [
    "BASELINE",
    "FEASIBILITY_SETTING",
    "SUMMARY_NAME",
    "has_paper_code",
    "paper_code_results",
    "paper_code_summary",
    "write_paper_code_summary",
]

#: The filter whose reaching the target makes an HC-HC mission feasible (B).
BASELINE = "passthrough"
#: The setting the feasibility rule applies to.
FEASIBILITY_SETTING = "hc-hc"
#: File name of the summary, next to ``summary.csv``.
SUMMARY_NAME = "summary_paper_code.csv"


def has_paper_code(results: pd.DataFrame) -> bool:
    """Whether ``results`` has every ``paper_code_<metric>`` column."""
    return all(PREFIX + key in results for key in KEYS)


def _common(results: pd.DataFrame) -> pd.Series:
    """True on the rows of (setting, mission) pairs that every filter of the setting ran (rule 1).

    Ran: successfully, with a defined lambda2.
    """
    ok = ok_runs(results)
    ok = ok[ok[PREFIX + "lambda2_min"].notna()]
    n_filters = results.groupby("setting")["filter"].nunique()
    done = ok.groupby(["setting", "mission"])["filter"].nunique().reset_index(name="n")
    done = done[done["n"].to_numpy() == n_filters.reindex(done["setting"]).to_numpy()]
    common = set(zip(done["setting"], done["mission"], strict=True))
    pairs = zip(results["setting"], results["mission"], strict=True)
    return pd.Series([pair in common for pair in pairs], index=results.index, dtype=bool)


def _feasible(results: pd.DataFrame, baseline: str, setting: str) -> pd.Series:
    """False on the rows of ``setting`` missions the baseline did not complete (rule 2).

    Those where the baseline's successful run did not bring every vessel to the target, or that have
    no such run.
    """
    ok = ok_runs(results)
    base = ok[(ok["setting"] == setting) & (ok["filter"] == baseline)]
    reached = base[base[PREFIX + "reached_fraction"].astype(float) >= 1.0]["mission"]
    in_setting = results["setting"] == setting
    return ~in_setting | results["mission"].isin(set(reached))


def paper_code_results(
    results: pd.DataFrame, *, baseline: str = BASELINE, setting: str = FEASIBILITY_SETTING
) -> pd.DataFrame:
    """The runs as the original notebook summarised them (module doc, rules 1-3).

    Returns the rows kept (failed runs kept unless rule 2 drops their mission), with each
    metric of :data:`~safeswarm.evaluation.paper_code.KEYS` replaced by its ``paper_code_``
    value (``lambda2_min`` by its absolute value) and the ``paper_code_`` columns removed.

    Parameters
    ----------
    results : pandas.DataFrame
        Study rows with the ``paper_code_`` columns (:func:`has_paper_code`).
    baseline, setting : str
        The feasibility rule's filter and setting (B, HC-HC).

    Raises
    ------
    KeyError
        A ``paper_code_`` column is missing.
    """
    missing = [PREFIX + key for key in KEYS if PREFIX + key not in results]
    if missing:
        raise KeyError(f"no paper-code columns {missing}")
    failed = ~results.index.isin(ok_runs(results).index)
    keep = (_common(results) | failed) & _feasible(results, baseline, setting)
    out = results[keep].copy()
    for key in KEYS:
        out[key] = out[PREFIX + key]
    out["lambda2_min"] = out["lambda2_min"].astype(float).abs()
    return out.drop(columns=[PREFIX + key for key in KEYS]).reset_index(drop=True)


def paper_code_summary(
    results: pd.DataFrame, *, baseline: str = BASELINE, setting: str = FEASIBILITY_SETTING
) -> pd.DataFrame:
    """The :func:`safeswarm.analysis.tables.summary` of :func:`paper_code_results`.

    The same columns and the same (setting, filter) rows in the same order as the normal summary of
    ``results`` (a row whose runs were all dropped has n_missions = n_failed = 0 and NaN
    statistics).
    """
    kept = summary(paper_code_results(results, baseline=baseline, setting=setting))
    rows = results[["setting", "filter"]].drop_duplicates()
    out = rows.merge(kept, on=["setting", "filter"], how="left")
    out[["n_missions", "n_failed"]] = out[["n_missions", "n_failed"]].fillna(0).astype(int)
    return out[[c for c in SUMMARY_COLUMNS if c in kept.columns]].reset_index(drop=True)


def write_paper_code_summary(results: pd.DataFrame, out_dir: str | Path) -> Path | None:
    """Write ``out_dir/summary_paper_code.csv`` (:func:`paper_code_summary`); returns its path.

    Only when ``results`` has the paper-code columns; else returns None (nothing written).
    """
    if not has_paper_code(results):
        return None
    path = Path(out_dir) / SUMMARY_NAME
    path.parent.mkdir(parents=True, exist_ok=True)
    paper_code_summary(results).to_csv(path, index=False)
    return path
