"""The energy check of a run, pooled over vessel-steps and steps beside the run means.

The implication is counted only where it has a case.

The runner writes per run the counts of :func:`safeswarm.evaluation.theory.energy_check`
(columns ``energy_vessel_steps`` ... ``energy_predicted_decreased_steps``,
:data:`safeswarm.evaluation.row.ENERGY_COLUMNS`). Per (setting, filter), over its successful
runs, :func:`energy_table` pools them:

- ``holds_share`` = sum n_holds / sum n_vessel_steps: how often the paper's per-vessel
  condition (Eq. 10) holds, step-weighted (``holds_run_mean`` beside it: the mean of the
  runs' fractions, what the report's "Further metrics" table shows);
- ``implication_where_holds`` = 1 - sum failures / sum n_holds: of the vessel-steps where the
  condition holds, the share with dH_i/dt <= 0; "vacuous" (NaN, ``vacuous`` True) where the
  condition never holds, so that a filter whose condition never applies does not read as
  100 %; ``implication_failures`` the vessel-steps where it held and H_i still grew;
- ``predicted_share`` = sum n_predicted / sum n_comparable: steps without edge changes at
  which the condition holds for every vessel; ``runs_with_predicted``: how many runs have
  any;
- ``predicted_decreased`` = sum n_predicted_decreased / sum n_predicted, the evidence (H fell
  over the step), step-weighted; ``predicted_decreased_run_mean`` the mean of the runs'
  fractions over the runs that have predicted steps;
- ``matched_decreased``: the matched baseline, H fell over the other comparable steps of the
  same runs (those with predicted steps): sum (n_comparable_decreased - n_predicted_decreased)
  / sum (n_comparable - n_predicted) over them;
- ``comparable_decreased`` = sum n_comparable_decreased / sum n_comparable, H fell over any
  step without edge changes.

Fractions with an empty denominator are NaN.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from safeswarm.analysis.stats import AnalysisError
from safeswarm.analysis.tables import markdown_table
from safeswarm.experiment.results_summary import ok_runs
from safeswarm.experiment.spec import SETTINGS

__all__ = ["COUNT_COLUMNS", "energy_markdown", "energy_section", "energy_table"]

#: The count columns the table pools (written by the runner since the statistics issue).
COUNT_COLUMNS = (
    "energy_vessel_steps",
    "energy_holds_count",
    "energy_implication_failures",
    "energy_comparable_steps",
    "energy_predicted_steps",
    "energy_comparable_decreased_steps",
    "energy_predicted_decreased_steps",
)


def _ratio(num: float, den: float) -> float:
    return float(num) / float(den) if den > 0 else math.nan


def energy_table(results: pd.DataFrame) -> pd.DataFrame:
    """The pooled energy check per (setting, filter) (module doc), settings in SETTINGS order.

    Raises
    ------
    AnalysisError
        The results have no count columns (rows made before the runner wrote them).
    """
    missing = [c for c in COUNT_COLUMNS if c not in results]
    if missing:
        raise AnalysisError(f"energy check: the results have no count column(s) {missing}")
    ok = ok_runs(results)
    present = set(ok["setting"])
    settings = [s for s in SETTINGS if s in present] + sorted(present - set(SETTINGS))
    rows = []
    for setting in settings:
        block = ok[ok["setting"] == setting]
        for key in dict.fromkeys(block["filter"].astype(str)):
            g = block[block["filter"] == key]
            c = {col: g[col].to_numpy(float) for col in COUNT_COLUMNS}
            holds = c["energy_holds_count"].sum()
            with_pred = c["energy_predicted_steps"] > 0
            other = c["energy_comparable_steps"][with_pred] - c["energy_predicted_steps"][with_pred]
            other_fell = (c["energy_comparable_decreased_steps"][with_pred]
                          - c["energy_predicted_decreased_steps"][with_pred])  # fmt: skip
            fractions = g["energy_predicted_decreased_fraction"].to_numpy(float)
            rows.append({
                "setting": setting, "filter": key, "runs": len(g),
                "vessel_steps": int(c["energy_vessel_steps"].sum()),
                "holds_share": _ratio(holds, c["energy_vessel_steps"].sum()),
                "holds_run_mean": float(g["energy_holds_fraction"].mean()),
                "implication_where_holds": _ratio(
                    holds - c["energy_implication_failures"].sum(), holds),
                "implication_failures": int(c["energy_implication_failures"].sum()),
                "vacuous": bool(holds == 0),
                "predicted_share": _ratio(c["energy_predicted_steps"].sum(),
                                          c["energy_comparable_steps"].sum()),
                "runs_with_predicted": int(with_pred.sum()),
                "predicted_steps": int(c["energy_predicted_steps"].sum()),
                "predicted_decreased": _ratio(c["energy_predicted_decreased_steps"].sum(),
                                              c["energy_predicted_steps"].sum()),
                "predicted_decreased_run_mean": (
                    float(np.nanmean(fractions[with_pred])) if with_pred.any() else math.nan),
                "matched_decreased": _ratio(other_fell.sum(), other.sum()),
                "comparable_decreased": _ratio(c["energy_comparable_decreased_steps"].sum(),
                                               c["energy_comparable_steps"].sum()),
            })  # fmt: skip
    return pd.DataFrame(rows)


def _pct(x: float) -> str:
    return "—" if math.isnan(x) else f"{100 * x:.1f} %"


def energy_markdown(table: pd.DataFrame) -> str:
    """:func:`energy_table` as Markdown, percentages to one decimal."""
    rows = []
    for r in table.itertuples():
        implication = (
            "vacuous (Eq. 10 never held)"
            if r.vacuous
            else f"{_pct(r.implication_where_holds)} ({r.implication_failures} failed)"
        )
        rows.append((
            r.setting.upper(), f"`{r.filter}`", r.runs,
            f"{_pct(r.holds_share)} (run mean {_pct(r.holds_run_mean)})", implication,
            f"{_pct(r.predicted_share)} ({r.predicted_steps} steps in "
            f"{r.runs_with_predicted} runs)",
            f"{_pct(r.predicted_decreased)} (run mean {_pct(r.predicted_decreased_run_mean)})",
            _pct(r.matched_decreased), _pct(r.comparable_decreased),
        ))  # fmt: skip
    header = [
        "setting", "filter", "runs", "vessel-steps meeting Eq. 10",
        "dH_i/dt ≤ 0 where Eq. 10 holds", "steps with Eq. 10 fleet-wide",
        "H fell over those steps", "H fell over the other steps of those runs",
        "H fell over all steps",
    ]  # fmt: skip
    return markdown_table(header, rows)


def energy_section(results: pd.DataFrame) -> str:
    """The report's section on the energy check: the pooled table, or why there is none."""
    head = "## The energy check, pooled (paper Eq. 10)\n\n"
    try:
        table = energy_table(results)
    except AnalysisError:
        return head + (
            "This run's rows hold only the per-run fractions (they were made before the runner "
            "wrote the energy check's counts), so the check cannot be pooled step by step here; "
            "the run means are in the table above.\n"
        )
    return head + (
        "Counted over vessel-steps and steps of all successful runs (`safeswarm.analysis."
        "energy`). The implication is counted only where the condition holds (vacuous where "
        'it never does). "Steps": control steps without an edge added or removed; H fell: '
        "H(t_k+1) <= H(t_k). The matched baseline is the other steps of the same runs.\n\n"
        + energy_markdown(table)
    )
