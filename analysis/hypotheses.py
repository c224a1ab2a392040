"""Judge a study's declared hypotheses: paired tests, one family, Holm's correction.

The hypotheses come from the run's own ``spec.json`` (:mod:`safeswarm.experiment.hypotheses`),
written before its first mission. For each (hypothesis, setting) the rows of candidate and
baseline on missions 0..n_missions-1 are paired by mission; a mission where either run failed
(``error``) or, for a mean, where either value is missing is left out, and the count of pairs
used is reported. The one-sided p-values (:mod:`~safeswarm.analysis.paired`: the exact McNemar
test or the Newcombe bound for rates, the paired t test for means) form one family, adjusted
by Holm's step-down method at the family's alpha
(:func:`statsmodels.stats.multitest.multipletests`): a claim is "supported" where its
adjusted p-value is below alpha, "not supported" otherwise. Until the run holds n_missions
missions of both filters the table shows the numbers so far and the verdict "pending (k of
n)", and no p-value enters a correction.
Everything else in a report is exploratory: intervals without verdicts.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from statsmodels.stats.multitest import multipletests

from safeswarm.analysis.paired import PairedResult, paired_means, paired_rates
from safeswarm.analysis.stats import AnalysisError
from safeswarm.evaluation.registry import METRICS, Metric
from safeswarm.experiment.hypotheses import Hypothesis
from safeswarm.experiment.results_summary import ok_runs
from safeswarm.experiment.rundir.results import FAULT_COLUMN
from safeswarm.experiment.rundir.run import Run

__all__ = ["HYPOTHESIS_COLUMNS", "hypotheses_markdown", "judge", "judge_run"]

#: Columns of :func:`judge`'s table.
HYPOTHESIS_COLUMNS = (
    "hypothesis", "setting", "fault", "candidate", "baseline", "metric", "claim", "margin",
    "better", "n_declared", "n", "candidate_value", "baseline_value", "difference", "low", "high",
    "discordant", "p", "p_wilcoxon", "p_holm", "alpha", "verdict",
)  # fmt: skip


def _pairs(rows: pd.DataFrame, h: Hypothesis, setting: str) -> tuple[np.ndarray, np.ndarray, int]:
    """(candidate, baseline) values of the missions both ran, and the missions present."""
    mine = rows[(rows["setting"] == setting) & (rows["mission"] < h.n_missions)]
    if h.fault:
        mine = mine[mine[FAULT_COLUMN] == h.fault]
    present = mine[mine["filter"].isin([h.candidate, h.baseline])]
    done = present.groupby("mission")["filter"].nunique()
    missions_done = int((done == 2).sum())
    ok = ok_runs(present)
    wide = ok.pivot_table(index="mission", columns="filter", values=h.metric, aggfunc="first")
    wide = wide.reindex(columns=[h.candidate, h.baseline]).dropna()
    return wide[h.candidate].to_numpy(float), wide[h.baseline].to_numpy(float), missions_done


def _test(h: Hypothesis, cand: np.ndarray, base: np.ndarray) -> dict[str, float | str]:
    """The paired test of ``h`` on the pairs, its values in the metric's own sign."""
    sign = 1.0 if h.lower_is_better else -1.0
    if METRICS[h.metric].kind == "indicator":
        if not h.lower_is_better:
            raise AnalysisError(f"{h.metric}: a rate where higher is better is not supported")
        r: PairedResult = paired_rates(cand.astype(bool), base.astype(bool), h.margin, h.alpha)
    else:
        r = paired_means(sign * cand, sign * base, h.margin, h.alpha)
    low, high = sorted((sign * r.low, sign * r.high))
    out: dict[str, float | str] = {
        "candidate_value": sign * r.candidate, "baseline_value": sign * r.baseline,
        "difference": sign * r.difference, "low": low, "high": high, "p": r.p,
        "p_wilcoxon": r.secondary_p,
    }  # fmt: skip
    if r.discordant is not None:
        out["discordant"] = f"{r.discordant[0]}/{r.discordant[1]}"
    return out


def judge(results: pd.DataFrame, hypotheses: tuple[Hypothesis, ...], settings: tuple[str, ...]
          ) -> pd.DataFrame:  # fmt: skip
    """The verdicts of ``hypotheses`` on a study's ``results`` (module doc), one row a test.

    ``settings`` are the study's (a hypothesis without settings is judged in each). Values in
    the metric's unit: the candidate's and baseline's means (rates), D = candidate - baseline
    and its 1 - 2 alpha interval; where lower is better the claim is D < 0 (superiority) or
    D < margin, where higher is better D > 0 or D > -margin (``better`` says which).
    """
    if not hypotheses:
        raise AnalysisError("the study declares no hypotheses ([[hypotheses]] in its spec)")
    rows = []
    for i, h in enumerate(hypotheses):
        for setting in h.settings or settings:
            cand, base, done = _pairs(results, h, setting)
            row = {
                "hypothesis": i, "setting": setting, "fault": h.fault, "candidate": h.candidate,
                "baseline": h.baseline, "metric": h.metric, "claim": h.claim,
                "margin": h.margin, "better": METRICS[h.metric].better,
                "n_declared": h.n_missions, "n": cand.size, "alpha": h.alpha,
            }  # fmt: skip
            if cand.size >= 2:
                row.update(_test(h, cand, base))
            row["verdict"] = "" if done >= h.n_missions else f"pending ({done} of {h.n_missions})"
            rows.append(row)
    table = pd.DataFrame(rows).reindex(columns=list(HYPOTHESIS_COLUMNS))
    complete = bool((table["verdict"] == "").all())
    table["p_holm"] = math.nan
    if complete:
        if table["p"].isna().any():
            raise AnalysisError("a declared comparison has fewer than 2 pairs of finite values")
        alpha = float(table["alpha"].iloc[0])
        reject, adjusted, _, _ = multipletests(table["p"].to_numpy(float), alpha, method="holm")
        table["p_holm"] = adjusted
        table["verdict"] = np.where(reject, "supported", "not supported")
    return table


def judge_run(run: Run) -> pd.DataFrame:
    """:func:`judge` of a run directory's declared hypotheses, on the rows it holds so far."""
    return judge(run.results_so_far(), run.spec.hypotheses, run.spec.settings)


def _shown(x: float, metric: Metric, sign: bool) -> str:
    """A value of ``metric`` as the table prints it ("-" where it is missing).

    A rate in % (a difference in signed points), a mean in the metric's display unit.
    """
    if not math.isfinite(x):
        return "-"
    if metric.kind == "indicator":
        return f"{100 * x:+.1f} pt" if sign else f"{100 * x:.1f} %"
    return f"{metric.to_display(x):+.4g}" if sign else f"{metric.to_display(x):.4g}"


def hypotheses_markdown(table: pd.DataFrame) -> str:
    """The verdict table as Markdown: one line a test, values as the metric prints them."""
    lines = [
        "| # | setting | claim | n | candidate | baseline | D (1 - 2 alpha interval) | p | "
        "p (Holm) | verdict |",
        "| ---: | --- | --- | ---: | ---: | ---: | --- | ---: | ---: | --- |",
    ]
    for r in table.itertuples():
        metric = METRICS[r.metric]
        unit = "" if metric.kind == "indicator" or metric.shown_unit == "-" else metric.shown_unit

        def shown(x: float, sign: bool = False, metric: Metric = metric) -> str:
            return _shown(x, metric, sign)

        claim = f"{r.candidate} vs {r.baseline}: {r.metric}{f' [{unit}]' if unit else ''}"
        claim += f" {r.claim}" + (f" under `{r.fault}`" if r.fault else "")
        if r.claim == "non-inferiority":
            claim += f" (margin {shown(r.margin, True).lstrip('+')})"
        lines.append(
            f"| {r.hypothesis} | {r.setting} | {claim} | {r.n} | {shown(r.candidate_value)} | "
            f"{shown(r.baseline_value)} | {shown(r.difference, True)} ({shown(r.low, True)}, "
            f"{shown(r.high, True)}) | {r.p:.3g} | {r.p_holm:.3g} | {r.verdict} |"
        )
    note = (
        "One family, Holm's correction. D = candidate - baseline on the same missions; a claim "
        "reads D < 0 (superiority) or D < margin (non-inferiority) where lower is better, "
        "D > 0 or D > -margin where higher is better. Rates: exact McNemar (superiority) or "
        "the one-sided Newcombe bound (non-inferiority); means: paired t test."
    )
    return "\n".join(lines) + "\n\n" + note + "\n"
