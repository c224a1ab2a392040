"""The paper's qualitative claims, checked on the paper's own numbers and on a run's.

:func:`check_claims` judges every claim of :data:`safeswarm.analysis.paper_numbers.PAPER_CLAIMS`
twice: on the paper's Table I with its published p-values, and on the run's summary with our tests
(:func:`safeswarm.analysis.stats.compare_filters`). A claim of kind

- ``"better"`` holds when filter a's rate or mean is strictly better than b's (lower, or
  higher for lambda2_min), and, for a claim about significance, when the one-sided test of
  "a better than b" rejects at ``alpha`` (``significant=False``: when it does not reject;
  an undefined test does not reject);
- ``"best"`` / ``"worst"`` holds when the filter alone holds the extremum among the paper's
  three filters (a shared extremum is "no");
- ``"gap_smaller"`` holds when |a - b| in its setting is smaller than in the other setting.

:func:`claims_section` is the report's section of the verdicts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import pandas as pd

from safeswarm.analysis.paper_numbers import (
    PAPER_CLAIMS,
    PAPER_LABELS,
    PAPER_P_VALUES,
    Claim,
    paper_table,
)
from safeswarm.analysis.report_text import extreme_text, extremes, fmt_p, per_setting, yes_no
from safeswarm.analysis.stats import TESTED_METRICS, compare_filters
from safeswarm.analysis.tables import format_value, markdown_table, summary

__all__ = ["CLAIM_COLUMNS", "check_claims", "claims_section", "paper_p"]

#: Columns of :func:`check_claims`.
CLAIM_COLUMNS: tuple[str, ...] = (
    "claim",
    "setting",
    "source",
    "paper",
    "paper_detail",
    "ours",
    "ours_detail",
    "agree",
)


def paper_p(setting: str, metric: str, a: str, b: str) -> str:
    """The paper's p-value of "``a`` better than ``b``" in ``setting`` on ``metric``, as text.

    For example "p = 6.3e-69", "p < 0.05", "n.s."; empty where the paper reports no such test.
    """
    for pv in PAPER_P_VALUES:
        if (pv.setting, pv.metric, pv.better, pv.worse) == (setting, metric, a, b):
            return "n.s." if pv.bound == "n.s." else f"p {pv.bound} {pv.p:.2g}"
    return ""


def _better(va: float, vb: float, lower: bool) -> bool | None:
    if math.isnan(va) or math.isnan(vb):
        return None
    return va < vb if lower else va > vb


def _judge(
    claim: Claim, table: pd.DataFrame, results: pd.DataFrame | None, alpha: float
) -> tuple[bool | None, str]:
    """Verdict and detail of ``claim`` on a summary ``table`` (indexed by setting, filter).

    ``results`` None: the table is the paper's, whose p-values are :data:`PAPER_P_VALUES`;
    otherwise significance comes from :func:`compare_filters` on ``results``.
    """
    info = TESTED_METRICS[claim.metric]
    col = info.summary_column
    s = claim.setting

    def value(setting: str, f: str) -> float:
        return float(table.at[(setting, f), col]) if (setting, f) in table.index else math.nan

    def shown(v: float) -> str:
        return format_value(v, info)  # summary values are in the display unit

    if claim.kind == "better":
        a, b = claim.filters
        va, vb = value(s, a), value(s, b)
        order = _better(va, vb, info.lower_is_better)
        detail = f"{PAPER_LABELS.get(a, a)} {shown(va)} vs {PAPER_LABELS.get(b, b)} {shown(vb)}"
        if order is None:
            return None, detail
        if va == vb:
            detail += " (a tie)"
        if results is None:
            p_text = paper_p(s, claim.metric, a, b)
            significant = order and p_text.startswith("p")
            detail += f"; {p_text}" if p_text else ""
        else:
            test = compare_filters(
                results, a, b, alpha=alpha, metrics=[claim.metric], settings=[s]
            ).iloc[0]
            significant = bool(test.p_a_better < alpha)
            detail += f"; p = {fmt_p(test.p_a_better)}" + (f" ({test.note})" if test.note else "")
        if claim.significant is None:
            return order, detail
        return (order and significant) if claim.significant else not significant, detail
    if claim.kind in ("best", "worst"):
        vals = {f: value(s, f) for f in PAPER_LABELS if (s, f) in table.index}
        detail = ", ".join(f"{PAPER_LABELS[f]} {shown(v)}" for f, v in vals.items())
        target = claim.filters[0]
        if target not in vals or len(vals) < 2 or any(map(math.isnan, vals.values())):
            return None, detail
        lower = info.lower_is_better == (claim.kind == "best")
        detail += f"; {'lowest' if lower else 'highest'}: {extreme_text(vals, info, lower)}"
        # a shared extremum is not the claim's: "RC has the lowest" needs RC alone there
        return extremes(vals, lower) == [target], detail
    # gap_smaller
    a, b = claim.filters
    gap = abs(value(s, a) - value(s, b))
    other = abs(value(claim.other_setting, a) - value(claim.other_setting, b))
    detail = f"{s.upper()} gap {shown(gap)} vs {claim.other_setting.upper()} gap {shown(other)}"
    if math.isnan(gap) or math.isnan(other):
        return None, detail
    return bool(gap < other), detail


def check_claims(
    results: pd.DataFrame,
    *,
    alpha: float = 0.05,
    claims: Sequence[Claim] = PAPER_CLAIMS,
) -> pd.DataFrame:
    """Check the paper's qualitative claims on our numbers and on the paper's own.

    Each claim gets a verdict on the paper's published numbers (Table I and its p-values)
    and on ours: ``"better"`` claims compare the two filters' rates or means (strictly),
    and, when the claim is about significance, need the one-sided test of
    :func:`safeswarm.analysis.stats.compare_filters` at ``alpha`` (``significant=False``: the test
    must *not* reject; an undefined test does not reject); ``"best"``/``"worst"`` claims
    need a strict extremum among the paper's three filters present (a filter that shares
    it is "no"; the detail names who holds it, ties as ties); ``"gap_smaller"``
    compares |a - b| between settings. A claim on a filter or setting missing from the
    run is "n/a".

    Returns
    -------
    pandas.DataFrame
        Columns :data:`CLAIM_COLUMNS`; ``paper``/``ours`` are "yes", "no" or "n/a",
        ``agree`` is "yes", "no" or "n/a".
    """
    ours = summary(results).set_index(["setting", "filter"])
    paper = paper_table().set_index(["setting", "filter"])
    rows = []
    for claim in claims:
        vp, dp = _judge(claim, paper, None, alpha)
        vo, do = _judge(claim, ours, results, alpha)
        rows.append(
            {
                "claim": claim.text,
                "setting": claim.setting,
                "source": claim.source,
                "paper": yes_no(vp),
                "paper_detail": dp,
                "ours": yes_no(vo),
                "ours_detail": do,
                "agree": "n/a" if vp is None or vo is None else yes_no(vp == vo),
            }
        )
    return pd.DataFrame(rows, columns=list(CLAIM_COLUMNS))


def _lowest_collisions_text(summary_df: pd.DataFrame) -> str:
    """One sentence: per setting, the filters of this run at the lowest collision rate.

    Ties are said as ties (:func:`extreme_text`); these are the filters Table I sets in bold.
    """
    metric = TESTED_METRICS["collision"]
    parts = [
        f"{setting.upper()} {extreme_text(values, metric, lower=True)}"
        for setting, values in per_setting(summary_df, metric).items()
    ]
    return "Lowest collision rate among this run's filters: " + "; ".join(parts) + "."


def claims_section(claims: pd.DataFrame, alpha: float, summary_df: pd.DataFrame) -> str:
    """The "Agreement with the paper's claims" section.

    The verdicts of :func:`check_claims`, how many agree, and who has the lowest collision rate.
    """
    rows = [
        (
            r.claim,
            r.setting.upper(),
            r.source,
            f"{r.paper}: {r.paper_detail}",
            f"{r.ours}: {r.ours_detail}",
            r.agree,
        )
        for r in claims.itertuples(index=False)
    ]
    counts = claims["agree"].value_counts()
    return (
        "## Agreement with the paper's claims\n\n"
        "Each qualitative claim of the paper, checked on the paper's own numbers (Table I, "
        f"its p-values) and on ours (significance: one-sided test at alpha = {alpha:g}). "
        f"{counts.get('yes', 0)} of {len(claims)} claims agree, {counts.get('no', 0)} "
        f"disagree, {counts.get('n/a', 0)} cannot be checked on this run. "
        f"{_lowest_collisions_text(summary_df)}\n\n"
        + markdown_table(["claim", "setting", "source", "paper", "ours", "agree"], rows)
    )
