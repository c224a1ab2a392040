"""The Table I sections of the report.

The tests, the notebooks' metrics, a second run beside the first, and the further metrics.

:func:`stats_section` lists every one-sided test of :func:`safeswarm.analysis.stats.compare_filters`
beside the paper's p-value: for rates the pooled two-sample z test of proportions,

    z = (p_a - p_b) / sqrt(p (1 - p) (1/n_a + 1/n_b)),   p = (k_a + k_b) / (n_a + n_b),

for means Welch's t test, t = (m_a - m_b) / sqrt(s_a^2/n_a + s_b^2/n_b) with the
Welch-Satterthwaite degrees of freedom. :func:`paper_code_section` gives Table I again with
the metrics as the original notebooks computed them (:mod:`safeswarm.analysis.paper_code`),
:func:`beside_section` the Table I of a second run of the same missions
(:func:`check_same_missions` makes sure they are), and :func:`further_section` the means of
the metrics Table I does not show.
"""

from __future__ import annotations

import math

import pandas as pd

from safeswarm.analysis.claims import paper_p
from safeswarm.analysis.paper_code import has_paper_code, paper_code_results, paper_code_summary
from safeswarm.analysis.paper_numbers import PAPER_LABELS
from safeswarm.analysis.report_differences import outside_interval_table
from safeswarm.analysis.report_text import fmt_metric, fmt_p
from safeswarm.analysis.stats import TESTED_METRICS, AnalysisError, compare_filters
from safeswarm.analysis.tables import (
    TABLE1_COLUMNS,
    format_value,
    markdown_table,
    summary,
    table1_markdown,
)
from safeswarm.experiment import Run
from safeswarm.experiment.results_summary import SUMMARY_METRICS

__all__ = [
    "beside_section",
    "check_same_missions",
    "further_section",
    "paper_code_section",
    "stats_section",
]


def stats_section(stats: pd.DataFrame) -> str:
    """The "Statistics" section.

    Every test of ``stats`` (:func:`compare_filters`) beside the paper's p-value of the same pair.
    """
    if stats.empty:
        return "## Statistics\n\nNo tests (no metric columns).\n"
    a, b, alpha = stats["filter_a"].iloc[0], stats["filter_b"].iloc[0], stats["alpha"].iloc[0]
    rows = []
    for r in stats.itertuples(index=False):
        paper = paper_p(r.setting, r.metric, a, b) or paper_p(r.setting, r.metric, b, a)
        if paper and not paper.startswith("n.s."):
            better = a if paper_p(r.setting, r.metric, a, b) else b
            paper = f"{PAPER_LABELS.get(better, better)} better, {paper}"
        winner = {"a": a, "b": b}.get(r.better, "—")
        rows.append(
            (
                r.setting.upper(),
                TESTED_METRICS[r.metric].label,
                f"{r.n_a} / {r.n_b}",
                fmt_metric(r.metric, r.value_a),
                fmt_metric(r.metric, r.value_b),
                f"{r.test} = {r.statistic:.3g}" if not math.isnan(r.statistic) else "n/a",
                f"{r.df:.3g}" if not math.isnan(r.df) else "—",
                fmt_p(r.p_a_better),
                fmt_p(r.p_b_better),
                winner,
                paper or "—",
                r.note or "",
            )
        )
    header = [
        "setting", "metric", "n", a, b, "statistic", "df", f"p({a} better)", f"p({b} better)",
        "significantly better", "paper", "note",
    ]  # fmt: skip
    return (
        f"## Statistics: `{a}` against `{b}`\n\n"
        "One-sided tests in both directions at alpha = "
        f"{alpha:g}, over the successful runs. Rates: pooled two-sample z test of "
        "proportions, z = (p_a - p_b) / sqrt(p(1 - p)(1/n_a + 1/n_b)), p = (k_a + k_b) / "
        "(n_a + n_b). Means: Welch's t test, t = (m_a - m_b) / sqrt(s_a²/n_a + s_b²/n_b) with "
        "Welch–Satterthwaite degrees of freedom. Better is lower for collisions, "
        "disconnections, IPM and d_min(T), higher for lambda2_min. The statistic is of "
        f"`{a}` minus `{b}`. Undefined tests (both rates 0 or 1, zero variance in both "
        "samples) have no p-value and give no mark.\n\n" + markdown_table(header, rows)
    )


def paper_code_section(results: pd.DataFrame, compare: tuple[str, str], alpha: float) -> str:
    """Table I again, from the same runs, with the metrics as the original notebooks computed them.

    See :mod:`safeswarm.evaluation.paper_code` and :mod:`safeswarm.analysis.paper_code`.
    """
    if not has_paper_code(results):
        return ""
    kept = paper_code_results(results)
    summary_df = paper_code_summary(results)
    dropped = {
        setting: results[results["setting"] == setting]["mission"].nunique()
        - kept[kept["setting"] == setting]["mission"].nunique()
        for setting in results["setting"].unique()
    }
    # the notebooks' rule may drop every mission of a filter (a B that never brings every
    # vessel in, a filter whose every run failed): the table then has no tests, and says so
    held = set(kept["filter"].astype(str))
    stats = compare_filters(kept, *compare, alpha=alpha) if set(compare) <= held else None
    untested = (
        ""
        if stats is not None
        else f"No mission of both `{compare[0]}` and `{compare[1]}` is left under this rule, "
        "so this table has no tests.\n\n"
    )
    return (
        "## Table I with the original notebooks' metrics\n\n"
        "The same runs, with Table I's metrics computed as the authors' notebooks computed "
        "them (`safeswarm/evaluation/paper_code.py` gives each definition and its source): "
        "lambda2 and disconnection hourly on the graph of threshold R_com - eps with the "
        "notebook's degree distance (east-west gaps scaled by cos(lat) of the degrees read "
        "as radians), lambda2 the second smallest distinct eigenvalue, disconnected iff "
        "lambda2_min < 1e-20; IPM on the hysteresis graph by Simpson's rule; d_min(T) the "
        "mean over vessels of each vessel's minimum distance to the target; in HC-HC the "
        "missions where B did not bring every vessel to the target are dropped "
        f"({dropped.get('hc-hc', 0)} missions here; FC-HC: {dropped.get('fc-hc', 0)}, "
        "missions without a successful run of every filter). The summary is "
        "`summary_paper_code.csv`.\n\n"
        + untested
        + table1_markdown(summary_df, stats)
        + "\n"
        + outside_interval_table(summary_df)
        + "\n"
    )


#: Spec fields two runs must share for their mission i to be the same mission.
_SAME_MISSIONS = ("seed", "missions_file", "n_agents", "hours", "world", "swarm", "sim", "planner")


def check_same_missions(run: Run, beside: Run) -> None:
    """Raise :class:`AnalysisError` unless the two runs draw the same missions on the same world.

    The same seed, world, fleet size, duration, swarm, simulator and planner settings.
    """
    a, b = run.spec.to_dict(), beside.spec.to_dict()
    differ = [key for key in _SAME_MISSIONS if a.get(key) != b.get(key)]
    if differ:
        raise AnalysisError(
            f"beside run {beside.root}: its study differs from {run.root} in {differ}, so its "
            "missions are not the same missions"
        )


def beside_section(beside: Run, compare: tuple[str, str], alpha: float) -> str:
    """Table I of a second run of the same world and set-up, with its own tests.

    For example more filters on fewer missions.
    """
    results = beside.results
    n = results["mission"].nunique()
    filters = ", ".join(f"`{f.key}`" for f in beside.spec.filters)
    text = (
        f"## Beside it: `{beside.root.name}`, {n} missions, filters {filters}\n\n"
        f"From the run directory `{beside.root}`: the same seed and set-up, so the same "
        "missions; every filter of a mission flies the same truth.\n\n"
        + table1_markdown(summary(results), compare_filters(results, *compare, alpha=alpha))
    )
    if has_paper_code(results):
        text += "\nWith the original notebooks' metrics:\n\n" + table1_markdown(
            paper_code_summary(results)
        )
    return text


def further_section(summary_df: pd.DataFrame) -> str:
    """The "Further metrics" section: the summary means of the metrics Table I does not show.

    The reached fraction, interference, filter failure rate, ...
    """
    further = [m for m in SUMMARY_METRICS if m not in TABLE1_COLUMNS]
    cols = [m for m in further if m.summary_column in summary_df]
    rows = [
        [
            r["setting"].upper(),
            f"`{r['filter']}`",
            *(format_value(r[m.summary_column], m) for m in cols),
        ]
        for _, r in summary_df.iterrows()
    ]
    return (
        "## Further metrics\n\nMeans over the successful runs (reached: fraction of vessels "
        "that entered the target; interference: mean over vessel-steps of |u - u_perf| / "
        "u_max; filter failure rate: fraction of vessel-steps where the filter failed).\n\n"
        + markdown_table(["setting", "filter", *(m.label for m in cols)], rows)
    )
