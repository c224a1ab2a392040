r"""Candidate safety layers against a baseline, per setting, on the missions both ran.

Is there a layer whose disconnection and collision rates are no higher than the baseline's
(LISIC as in Table I) and whose d_min(T) is lower by more than its interval, over at least
200 missions in every setting? Each candidate is a filter of some run directory (a sweep, a
probe, a study); it is compared with the baseline filter of another (or the same) run on the
missions both have done, per setting, with the tests of :mod:`safeswarm.analysis.stats`:

- rates (disconnection, collision): the one-sided z test of "the candidate's rate is higher"
  (:func:`safeswarm.analysis.stats.proportion_test` through
  :func:`~safeswarm.analysis.stats.compare_filters`); the criterion asks that it is not significant
  at ``alpha`` (a test undefined because both rates are 0 counts as not higher);
- d_min(T): the one-sided Welch test of "the candidate's mean is lower"; the criterion asks
  that it is significant at ``alpha``.

A candidate meets the criterion in a setting when all three hold and both sides have at
least ``min_missions`` missions; it meets the question when it does so in every setting.
Rates are given with 95 % Wilson intervals, d_min(T) as mean ± 1.96 standard errors [km].
Runs still running or stopped part way are read as far as they got
(:meth:`~safeswarm.experiment.rundir.run.Run.results_so_far`), and the table says how many
missions each comparison used.

    safeswarm candidates --baseline paper/run:lisic \
        --candidate paper/beyond/lisic_rho3:lisic_thrustfull_rho3 [--candidate ...] \
        [--out paper/beyond/candidates]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from safeswarm.analysis.figures import dmin_km_mean_sem
from safeswarm.analysis.stats import AnalysisError, compare_filters, ok_runs, wilson_interval
from safeswarm.errors import StudyError
from safeswarm.experiment.rundir.run import Run

__all__ = [
    "CANDIDATE_COLUMNS",
    "Source",
    "candidate_table",
    "candidates_markdown",
    "load_source",
]

#: Columns of :func:`candidate_table`.
CANDIDATE_COLUMNS: tuple[str, ...] = (
    "candidate",
    "setting",
    "n",
    "disconnection",
    "disconnection_lo",
    "disconnection_hi",
    "baseline_disconnection",
    "p_disconnection_higher",
    "collision",
    "collision_lo",
    "collision_hi",
    "baseline_collision",
    "p_collision_higher",
    "dmin_km",
    "dmin_km_ci",
    "baseline_dmin_km",
    "baseline_dmin_km_ci",
    "p_dmin_lower",
    "reached",
    "baseline_reached",
    "meets",
    "why",
)


@dataclass(frozen=True)
class Source:
    """A filter of a run directory: ``RUN:FILTER``, shown as ``label`` (default FILTER)."""

    run: Path
    filter: str
    label: str

    @classmethod
    def parse(cls, text: str) -> Source:
        """``RUN:FILTER`` or ``RUN:FILTER=LABEL``."""
        run, sep, rest = text.rpartition(":")
        if not sep or not run or not rest:
            raise AnalysisError(f"{text!r}: expected RUN:FILTER or RUN:FILTER=LABEL")
        key, _, label = rest.partition("=")
        return cls(Path(run), key, label or key)


def load_source(source: Source) -> pd.DataFrame:
    """The successful rows of ``source``'s filter, as far as its run got, relabelled.

    Raises
    ------
    AnalysisError
        The run cannot be read, or has no rows of the filter.
    """
    try:
        rows = Run.open(source.run).results_so_far()
    except StudyError as err:
        raise AnalysisError(f"{source.run}: {err}") from err
    if "fault" in rows:
        raise AnalysisError(f"{source.run}: a fault study; compare fault-free runs")
    mine = ok_runs(rows[rows["filter"] == source.filter])
    if mine.empty:
        known = sorted(rows["filter"].unique())
        raise AnalysisError(f"{source.run}: no rows of filter {source.filter!r} (has {known})")
    return mine.assign(filter=source.label)


def _rate(rows: pd.DataFrame, column: str) -> tuple[float, float, float]:
    values = rows[column].astype(bool)
    lo, hi = wilson_interval(int(values.sum()), len(values))
    return float(values.mean()), lo, hi


def _p(stats: pd.DataFrame, metric: str, column: str) -> float:
    row = stats[stats["metric"] == metric]
    return float(row[column].iloc[0]) if len(row) else math.nan


def candidate_table(
    baseline: pd.DataFrame,
    candidates: Sequence[pd.DataFrame],
    alpha: float = 0.05,
    min_missions: int = 200,
) -> pd.DataFrame:
    """Each candidate against the baseline, per setting, on the missions both have done.

    Parameters
    ----------
    baseline : pandas.DataFrame
        Successful rows of one filter (its ``filter`` column one label).
    candidates : sequence of pandas.DataFrame
        Successful rows of one filter each, labelled apart from the baseline.
    alpha : float
        Level of each one-sided test.
    min_missions : int
        Missions a comparison needs before a candidate can meet the criterion.

    Returns
    -------
    pandas.DataFrame
        One row per candidate and setting, columns :data:`CANDIDATE_COLUMNS`: rates as
        fractions, d_min(T) in km with the half-width 1.96 SEM of its 95 % interval,
        one-sided p-values, ``meets`` and ``why`` (what fails, or empty).
    """
    (base_label,) = baseline["filter"].unique()
    records = []
    for cand in candidates:
        (label,) = cand["filter"].unique()
        if label == base_label:
            raise AnalysisError(f"candidate {label!r} has the baseline's label")
        for setting in cand["setting"].unique():
            c = cand[cand["setting"] == setting]
            b = baseline[baseline["setting"] == setting]
            common = np.intersect1d(c["mission"].unique(), b["mission"].unique())
            if common.size == 0:
                raise AnalysisError(f"{label}, {setting}: no mission in common with the baseline")
            c, b = c[c["mission"].isin(common)], b[b["mission"].isin(common)]
            stats = compare_filters(
                pd.concat([c, b]), label, base_label, alpha=alpha,
                metrics=("disconnection", "collision", "dmin_target"), settings=(setting,),
            )  # fmt: skip
            rec = {"candidate": label, "setting": setting, "n": int(common.size)}
            for metric in ("disconnection", "collision"):
                rec[metric], rec[f"{metric}_lo"], rec[f"{metric}_hi"] = _rate(c, metric)
                rec[f"baseline_{metric}"] = _rate(b, metric)[0]
                rec[f"p_{metric}_higher"] = _p(stats, metric, "p_b_better")
            for side, rows in (("", c), ("baseline_", b)):
                mean, sem, _ = dmin_km_mean_sem(rows)
                rec[f"{side}dmin_km"], rec[f"{side}dmin_km_ci"] = mean, 1.96 * sem
                rec[f"{side}reached" if side else "reached"] = float(
                    rows["reached_fraction"].mean()
                )
            rec["p_dmin_lower"] = _p(stats, "dmin_target", "p_a_better")
            why = []
            if common.size < min_missions:
                why.append(f"{common.size} < {min_missions} missions")
            for metric in ("disconnection", "collision"):
                p = rec[f"p_{metric}_higher"]
                if p < alpha:
                    why.append(f"{metric} higher (p = {p:.2g})")
            if not rec["p_dmin_lower"] < alpha:
                why.append(f"d_min(T) not lower (p = {rec['p_dmin_lower']:.2g})")
            rec["meets"], rec["why"] = not why, "; ".join(why)
            records.append(rec)
    return pd.DataFrame.from_records(records, columns=list(CANDIDATE_COLUMNS))


def _pct(x: float, lo: float | None = None, hi: float | None = None) -> str:
    if lo is None or hi is None:
        return f"{100 * x:.1f} %"
    return f"{100 * x:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def candidates_markdown(table: pd.DataFrame, baseline: str) -> str:
    """The table as markdown: one line per candidate and setting.

    The baseline's values stand beside the candidate's, then the p-values and the verdict.
    """
    head = (
        "| candidate | setting | missions | disconnection | vs "
        f"{baseline} | p (higher) | collision | vs {baseline} | p (higher) | d_min(T) km | "
        f"vs {baseline} | p (lower) | reached | meets |\n"
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|\n"
    )
    lines = []
    for r in table.itertuples(index=False):
        verdict = "yes" if r.meets else f"no: {r.why}"
        lines.append(
            f"| {r.candidate} | {r.setting.upper()} | {r.n} | "
            f"{_pct(r.disconnection, r.disconnection_lo, r.disconnection_hi)} | "
            f"{_pct(r.baseline_disconnection)} | {r.p_disconnection_higher:.2g} | "
            f"{_pct(r.collision, r.collision_lo, r.collision_hi)} | "
            f"{_pct(r.baseline_collision)} | {r.p_collision_higher:.2g} | "
            f"{r.dmin_km:.2f} ± {r.dmin_km_ci:.2f} | "
            f"{r.baseline_dmin_km:.2f} ± {r.baseline_dmin_km_ci:.2f} | {r.p_dmin_lower:.2g} | "
            f"{_pct(r.reached)} (vs {_pct(r.baseline_reached)}) | {verdict} |"
        )
    return head + "\n".join(lines) + "\n"
