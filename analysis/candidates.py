r"""Candidate safety layers against a baseline, per setting, paired on the missions both ran.

A screening tool (exploratory: its verdicts choose what to confirm, they do not confirm;
a confirmation declares its hypotheses in a study spec, :mod:`safeswarm.experiment.hypotheses`).
Is there a layer whose disconnection and collision rates are not worse than the baseline's
(LISIC as in Table I) by more than a margin and whose d_min(T) is lower, over at least
``min_missions`` missions in every setting? Each candidate is a filter of some run directory
(a sweep, a probe, a study); it is compared with the baseline filter of another (or the same)
run on the missions both have done, per setting, paired by mission with the tests of
:mod:`safeswarm.analysis.paired` (both runs must fly the same missions on the same truth, as
runs of one study spec do):

- rates (disconnection, collision): non-inferiority, D = candidate - baseline < margin
  (``margin_disconnection``, ``margin_collision``; the one-sided Newcombe bound's p-value,
  :func:`~safeswarm.analysis.paired.rate_non_inferiority`), with D and its one-sided upper
  bound ``<rate>_diff_hi`` at 1 - ``alpha``;
- d_min(T): superiority, the one-sided paired t test of mean(candidate - baseline) < 0.

All the p-values of a table form one family, adjusted by Holm's method
(:func:`statsmodels.stats.multitest.multipletests`, ``p_*_holm``). A candidate meets the
criterion in a setting when the three adjusted p-values fall below ``alpha`` and the pairs
number at least ``min_missions``. Rates are given with 95 % Wilson intervals, d_min(T) as
mean ± 1.96 standard errors [km]. Runs still running or stopped part way are read as far as
they got (:meth:`~safeswarm.experiment.rundir.run.Run.results_so_far`), and the table says
how many pairs each comparison used.

    safeswarm candidates --baseline paper/run:lisic \
        --candidate paper/beyond/lisic_rho3:lisic_thrustfull_rho3 [--candidate ...] \
        [--out paper/beyond/candidates]
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from statsmodels.stats.multitest import multipletests

from safeswarm.analysis.figures import dmin_km_mean_sem
from safeswarm.analysis.paired import paired_means, paired_rates
from safeswarm.analysis.stats import AnalysisError, ok_runs, wilson_interval
from safeswarm.errors import StudyError
from safeswarm.experiment.rundir.run import Run

__all__ = [
    "CANDIDATE_COLUMNS",
    "MARGINS",
    "Source",
    "candidate_table",
    "candidates_markdown",
    "load_source",
]

#: Columns of :func:`candidate_table`.
CANDIDATE_COLUMNS: tuple[str, ...] = (
    "candidate", "setting", "n",
    *(f"{p}{m}{q}" for m in ("disconnection", "collision")
      for p, q in (("", ""), ("", "_lo"), ("", "_hi"), ("baseline_", ""), ("", "_diff"),
                   ("", "_diff_hi"), ("p_", ""), ("p_", "_holm"))),
    "dmin_km", "dmin_km_ci", "baseline_dmin_km", "baseline_dmin_km_ci", "dmin_diff_km",
    "p_dmin_lower", "p_dmin_lower_holm", "reached", "baseline_reached", "meets", "why",
)  # fmt: skip

#: Default non-inferiority margins of the rates (proportions), as the confirmatory run's.
MARGINS = {"disconnection": 0.03, "collision": 0.02}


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


def candidate_table(
    baseline: pd.DataFrame,
    candidates: Sequence[pd.DataFrame],
    alpha: float = 0.05,
    min_missions: int = 200,
    *,
    margin_disconnection: float = MARGINS["disconnection"],
    margin_collision: float = MARGINS["collision"],
) -> pd.DataFrame:
    """Each candidate against the baseline, per setting, paired on the missions both have done.

    Parameters
    ----------
    baseline : pandas.DataFrame
        Successful rows of one filter (its ``filter`` column one label).
    candidates : sequence of pandas.DataFrame
        Successful rows of one filter each, labelled apart from the baseline.
    alpha : float
        Family-wise level (Holm over every p-value of the table).
    min_missions : int
        Pairs a comparison needs before a candidate can meet the criterion.
    margin_disconnection, margin_collision : float
        Non-inferiority margins of the rates (proportions, > 0).

    Returns
    -------
    pandas.DataFrame
        One row per candidate and setting, columns :data:`CANDIDATE_COLUMNS`: rates as
        fractions, paired differences D = candidate - baseline with their one-sided upper
        bounds, d_min(T) in km with the half-width 1.96 SEM of its 95 % interval and the
        mean paired difference, one-sided p-values and their Holm adjustments, ``meets``
        and ``why`` (what fails, or empty).
    """
    (base_label,) = baseline["filter"].unique()
    margins = {"disconnection": margin_disconnection, "collision": margin_collision}
    for metric, margin in margins.items():
        if not (isinstance(margin, int | float) and margin > 0):
            raise AnalysisError(f"margin of {metric}: must be > 0, got {margin!r}")
    records = []
    for cand in candidates:
        (label,) = cand["filter"].unique()
        if label == base_label:
            raise AnalysisError(f"candidate {label!r} has the baseline's label")
        for setting in cand["setting"].unique():
            c = cand[cand["setting"] == setting].drop_duplicates("mission").set_index("mission")
            b = baseline[baseline["setting"] == setting].drop_duplicates("mission")
            b = b.set_index("mission")
            common = np.intersect1d(c.index, b.index)
            if common.size < 2:
                raise AnalysisError(
                    f"{label}, {setting}: {common.size} missions in common with the baseline "
                    "(a paired comparison needs 2)"
                )
            c, b = c.loc[common], b.loc[common]
            rec: dict = {"candidate": label, "setting": setting, "n": int(common.size)}
            for metric, margin in margins.items():
                rec[metric], rec[f"{metric}_lo"], rec[f"{metric}_hi"] = _rate(c, metric)
                rec[f"baseline_{metric}"] = _rate(b, metric)[0]
                r = paired_rates(c[metric].to_numpy(bool), b[metric].to_numpy(bool), margin,
                                 alpha)  # fmt: skip
                rec[f"{metric}_diff"], rec[f"{metric}_diff_hi"] = r.difference, r.high
                rec[f"p_{metric}"] = r.p
            for side, rows in (("", c), ("baseline_", b)):
                mean, sem, _ = dmin_km_mean_sem(rows)
                rec[f"{side}dmin_km"], rec[f"{side}dmin_km_ci"] = mean, 1.96 * sem
                rec[f"{side}reached"] = float(rows["reached_fraction"].mean())
            d = paired_means(c["dmin_target"].to_numpy(float), b["dmin_target"].to_numpy(float))
            rec["dmin_diff_km"], rec["p_dmin_lower"] = d.difference / 1e3, d.p
            records.append(rec)
    table = pd.DataFrame.from_records(records)
    tests = ["p_disconnection", "p_collision", "p_dmin_lower"]
    if len(table):
        flat = table[tests].to_numpy(float).ravel()
        adjusted = multipletests(flat, alpha, method="holm")[1].reshape(len(table), 3)
        for j, col in enumerate(tests):
            table[f"{col}_holm"] = adjusted[:, j]
    whys = []
    for rec in table.to_dict("records"):
        why = []
        if rec["n"] < min_missions:
            why.append(f"{rec['n']} < {min_missions} missions")
        for metric, margin in margins.items():
            p = rec[f"p_{metric}_holm"]
            if not p < alpha:
                why.append(f"{metric} not within {100 * margin:g} pt (Holm p = {p:.2g})")
        if not rec["p_dmin_lower_holm"] < alpha:
            why.append(f"d_min(T) not lower (Holm p = {rec['p_dmin_lower_holm']:.2g})")
        whys.append("; ".join(why))
    table["why"] = whys
    table["meets"] = table["why"] == ""
    return table.reindex(columns=list(CANDIDATE_COLUMNS))


def _pct(x: float, lo: float | None = None, hi: float | None = None) -> str:
    if lo is None or hi is None:
        return f"{100 * x:.1f} %"
    return f"{100 * x:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def _pt(x: float) -> str:
    return f"{100 * x:+.1f}"


def candidates_markdown(table: pd.DataFrame, baseline: str) -> str:
    """The table as markdown: one line per candidate and setting.

    The baseline's values stand beside the candidate's, then the paired difference (with its
    one-sided upper bound for a rate), the Holm-adjusted p-value, and the verdict.
    """
    head = (
        f"| candidate | setting | pairs | disconnection | vs {baseline} | D [upper] pt | "
        f"p (Holm) | collision | vs {baseline} | D [upper] pt | p (Holm) | d_min(T) km | "
        f"vs {baseline} | mean D km | p (Holm) | reached | meets |\n"
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|\n"
    )
    lines = []
    for r in table.itertuples(index=False):
        verdict = "yes" if r.meets else f"no: {r.why}"
        cells = [r.candidate, r.setting.upper(), str(r.n)]
        for m in ("disconnection", "collision"):
            cells += [
                _pct(getattr(r, m), getattr(r, f"{m}_lo"), getattr(r, f"{m}_hi")),
                _pct(getattr(r, f"baseline_{m}")),
                f"{_pt(getattr(r, f'{m}_diff'))} [{_pt(getattr(r, f'{m}_diff_hi'))}]",
                f"{getattr(r, f'p_{m}_holm'):.2g}",
            ]
        cells += [
            f"{r.dmin_km:.2f} ± {r.dmin_km_ci:.2f}",
            f"{r.baseline_dmin_km:.2f} ± {r.baseline_dmin_km_ci:.2f}",
            f"{r.dmin_diff_km:+.2f}", f"{r.p_dmin_lower_holm:.2g}",
            f"{_pct(r.reached)} (vs {_pct(r.baseline_reached)})", verdict,
        ]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    note = (
        "\nPaired by mission (exploratory screening). Rates: non-inferiority, D = candidate - "
        "baseline in points with its one-sided upper bound (Newcombe); d_min(T): paired t "
        "test of a lower mean. p: Holm-adjusted over every test of the table.\n"
    )
    return head + "\n".join(lines) + "\n" + note
