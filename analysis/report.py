"""The reproduction report: ``README.md`` from a run directory.

:func:`write_report` writes the set-up beside the paper's, our Table I beside the paper's,
the significance tests, further metrics, the figures, an automatic check of the paper's
qualitative claims on our numbers (:func:`check_claims`), the places where our numbers
differ from the paper's, a free-text discussion and the command that regenerates it all.
"""

from __future__ import annotations

import math
import os
import shlex
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pandas as pd

from analysis.paper_code import (
    has_paper_code,
    paper_code_results,
    paper_code_summary,
    write_paper_code_summary,
)
from analysis.paper_numbers import (
    PAPER_CITATION,
    PAPER_CLAIMS,
    PAPER_LABELS,
    PAPER_N_MISSIONS,
    PAPER_P_VALUES,
    PAPER_SETUP,
    Claim,
    paper_table,
)
from analysis.stats import METRICS, AnalysisError, cell_interval, compare_filters
from analysis.tables import (
    TABLE1_COLUMNS,
    format_value,
    markdown_table,
    summary,
    table1_markdown,
)
from safeswarm.experiment import Run
from safeswarm.experiment.provenance import format_provenance
from safeswarm.experiment.results_summary import SUMMARY_METRICS
from safeswarm.experiment.worlds.sampled import posix_to_datetime
from safeswarm.metrics import METRICS as ALL_METRICS
from safeswarm.metrics import Metric
from safeswarm.missions import Mission
from safeswarm.ocean.synthetic import in_gulf_basin

__all__ = [
    "CLAIM_COLUMNS",
    "FIGURE_CAPTIONS",
    "REACHED_GAP",
    "check_claims",
    "regenerate_command",
    "write_report",
]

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

#: A safety filter whose mean reached fraction lies more than this (a fraction of the fleet,
#: 0.05 = 5 percentage points) below B's gets its own sentence in the report.
REACHED_GAP = 0.05

#: One-line captions of the figures of :func:`analysis.figures.make_figures`, by key.
FIGURE_CAPTIONS: MappingProxyType[str, str] = MappingProxyType(
    {
        "potential": "The pair potential psi(d) for several kappa (paper Fig. 2).",
        "missions": "The missions of this run on a map (paper Fig. 3).",
        "distributions": "IPM and lambda2_min per filter and setting over the missions "
        "(paper Fig. 4).",
        "tradeoff": "Disconnection rate against mean d_min(T) per filter and setting, "
        "with intervals.",
        "theory": "Fraction of vessel-steps meeting the energy-decrease inequality (Eq. 10) "
        "and its implication.",
        "example": "One mission, filters side by side (paper Fig. 5).",
        "energy": "Tension energy H(t) of one trajectory and the Eq. 10 check over time.",
    }
)


# ---------------------------------------------------------------------------------------
# formatting


def _fmt_p(p: float) -> str:
    if p is None or math.isnan(p):
        return "n/a"
    if p == 0:
        return "< 1e-300"
    return f"{p:.2g}"


def _fmt_metric(metric: str, value: float) -> str:
    """A value (stored unit, e.g. m) of a :data:`~analysis.stats.METRICS` metric in Table I
    style, in the registry's display unit (e.g. km)."""
    info = METRICS[metric]
    return format_value(info.to_display(value), info)


def _yes(v: bool | None) -> str:
    return "n/a" if v is None else "yes" if v else "no"


#: Characters with a meaning in Markdown inline text, backslash-escaped in error messages
#: (``markdown_table`` escapes "|" and newlines).
_MARKDOWN_SPECIALS = frozenset("\\`*_[]<>#~")


def _error_line(message: str) -> str:
    """The first line of an error message, whole, Markdown specials escaped, and how many
    lines follow it ("(and 3 more lines)")."""
    lines = message.splitlines() or [""]
    text = "".join("\\" + c if c in _MARKDOWN_SPECIALS else c for c in lines[0])
    more = len(lines) - 1
    return text + (f" (and {more} more line{'s' if more > 1 else ''})" if more else "")


def _start_time(mission: Mission) -> str:
    """A mission's start: UTC date and time for a geographic mission (POSIX t0,
    "2021-11-24 12:00 UTC"), seconds and hours for an analytic one (``frame`` None)."""
    if mission.frame is None:
        return f"t0 = {mission.t0:g} s ({mission.t0 / 3600.0:.1f} h)"
    stamp = posix_to_datetime(mission.t0)
    unit = "m" if stamp.astype(int) % 60 == 0 else "s"
    return np.datetime_as_string(stamp, unit=unit).replace("T", " ") + " UTC"


def _filter_name(key: str) -> str:
    """The paper's label of a filter (B, RC, LISIC), else its key."""
    return PAPER_LABELS.get(key, key)


def _and(names: Sequence[str]) -> str:
    """ "A", "A and B", "A, B and C"."""
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _extremes(values: Mapping[str, float], lower: bool) -> list[str]:
    """The keys at the lowest (``lower``) or highest of the non-NaN ``values``: every key
    that ties with it (relative tolerance 1e-12, as Table I's bold)."""
    finite = {k: v for k, v in values.items() if not math.isnan(v)}
    if not finite:
        return []
    best = min(finite.values()) if lower else max(finite.values())
    return [k for k, v in finite.items() if math.isclose(v, best, rel_tol=1e-12, abs_tol=0.0)]


def _extreme_text(values: Mapping[str, float], metric: Metric, lower: bool) -> str:
    """Who holds the lowest (highest) of ``values`` (filter -> summary value), ties said as
    ties: "RC (0.0 %)", "RC and LISIC, both 0.0 %", "B, RC and LISIC, all 0.0 %"; a
    runner-up that prints the same is named ("LISIC's 0.0 % is higher before rounding")."""
    keys = _extremes(values, lower)
    if not keys:
        return "n/a"
    shown = format_value(values[keys[0]], metric)
    names = _and([_filter_name(k) for k in keys])
    if len(keys) == 1:
        text = f"{names} ({shown})"
    else:
        text = f"{names}, {'both' if len(keys) == 2 else 'all'} {shown}"
    alike = [
        _filter_name(k) + "'s"
        for k, v in values.items()
        if k not in keys and not math.isnan(v) and format_value(v, metric) == shown
    ]
    if alike:
        side = "higher" if lower else "lower"
        verb = "is" if len(alike) == 1 else "are"
        text += f"; {_and(alike)} {shown} {verb} {side} before rounding"
    return text


# ---------------------------------------------------------------------------------------
# claims


def _paper_p(setting: str, metric: str, a: str, b: str) -> str:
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
    info = METRICS[claim.metric]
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
            p_text = _paper_p(s, claim.metric, a, b)
            significant = order and p_text.startswith("p")
            detail += f"; {p_text}" if p_text else ""
        else:
            test = compare_filters(
                results, a, b, alpha=alpha, metrics=[claim.metric], settings=[s]
            ).iloc[0]
            significant = bool(test.p_a_better < alpha)
            detail += f"; p = {_fmt_p(test.p_a_better)}" + (f" ({test.note})" if test.note else "")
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
        detail += f"; {'lowest' if lower else 'highest'}: {_extreme_text(vals, info, lower)}"
        # a shared extremum is not the claim's: "RC has the lowest" needs RC alone there
        return _extremes(vals, lower) == [target], detail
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
    :func:`analysis.stats.compare_filters` at ``alpha`` (``significant=False``: the test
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
                "paper": _yes(vp),
                "paper_detail": dp,
                "ours": _yes(vo),
                "ours_detail": do,
                "agree": "n/a" if vp is None or vo is None else _yes(vp == vo),
            }
        )
    return pd.DataFrame(rows, columns=list(CLAIM_COLUMNS))


# ---------------------------------------------------------------------------------------
# sections


def _setup_section(run: Run) -> str:
    spec = run.spec
    world_text = spec.world.name
    params = {k: v for k, v in spec.world.to_dict().items() if k != "name"}
    if params:
        world_text += " (" + ", ".join(f"{k} = {v}" for k, v in params.items()) + ")"
    filters = []
    for f in spec.filters:
        extra = {k: v for k, v in f.to_dict().items() if k not in ("name", "label")}
        text = f"`{f.key}`"
        if f.key != f.name:
            text += f" = {f.name}"
        if f.key in PAPER_LABELS:
            text += f" ({PAPER_LABELS[f.key]})"
        if extra:
            text += " [" + ", ".join(f"{k} = {v}" for k, v in extra.items()) + "]"
        filters.append(text)
    mission_text = f"{run.results['mission'].nunique()} (seed {spec.seed})"
    if spec.missions_file:
        mission_text += f", from {spec.missions_file}"
    rows = [
        ("world", world_text, PAPER_SETUP["world"]),
        ("missions", mission_text, PAPER_SETUP["missions"]),
        ("fleet size", f"{spec.n_agents} vessels", PAPER_SETUP["fleet size"]),
        ("duration", f"{spec.hours} h", PAPER_SETUP["duration"]),
        (
            "time step",
            f"{spec.sim.dt} s (substep {spec.sim.substep} s)",
            PAPER_SETUP["time step"],
        ),
        ("settings", ", ".join(spec.settings), PAPER_SETUP["settings"]),
        ("filters", "; ".join(filters), PAPER_SETUP["filters"]),
        (
            "swarm",
            ", ".join(f"{k} {v}" for k, v in spec.swarm.to_dict().items()),
            PAPER_SETUP["swarm"],
        ),
        (
            "planner",
            "mt-HJR, " + ", ".join(f"{k} {v}" for k, v in spec.planner.to_dict().items()),
            "mt-HJR",
        ),
    ]
    text = "## Set-up\n\n" + markdown_table(["", "this run", "paper"], rows)
    text += "\nWhere the rows were computed (`provenance.json`):\n\n" + markdown_table(
        ["", "this run"], format_provenance(run.provenance)
    )
    if spec.world.name == "gulf":
        text += "\n" + _gulf_missions_text(run.missions)
    errors = run.results["error"].fillna("").astype(str)
    failed = run.results[errors != ""]
    text += (
        f"\nRuns: {len(run.results)} (mission x setting x filter), {len(failed)} failed "
        "(counted in the tables, left out of every statistic).\n"
    )
    if len(failed):
        text += "\n" + _failures_table(failed, run.missions)
    return text


def _gulf_missions_text(missions: Sequence[Mission | None]) -> str:
    """Where the missions of a Gulf study lie: their targets and vessel starts counted
    inside and outside :func:`safeswarm.ocean.synthetic.in_gulf_basin` (the basin west of
    Florida and north of Cuba)."""
    sampled = [m for m in missions if m is not None]
    targets_out = starts_out = missions_out = n_starts = 0
    for m in sampled:
        x = np.concatenate([[m.target[0]], m.starts[:, 0]])
        y = np.concatenate([[m.target[1]], m.starts[:, 1]])
        inside = in_gulf_basin(*m.frame.to_lonlat(x, y))
        targets_out += int(not inside[0])
        starts_out += int(np.count_nonzero(~inside[1:]))
        missions_out += int(not inside.all())
        n_starts += m.n_agents
    unsampled = len(missions) - len(sampled)
    basin = "the Gulf basin (`safeswarm.ocean.synthetic.in_gulf_basin`)"
    if missions_out == 0:
        text = (
            f"Where the missions lie: all {len(sampled)} targets and all {n_starts} vessel "
            f"starts lie inside {basin}"
        )
    else:
        text = (
            f"Where the missions lie: {targets_out} of the {len(sampled)} targets and "
            f"{starts_out} of the {n_starts} vessel starts (in {missions_out} missions) lie "
            f"outside {basin}, the others inside"
        )
    if unsampled:
        text += f"; {unsampled} missions could not be sampled (their rows carry the error)"
    return text + ".\n"


def _failures_table(failed: pd.DataFrame, missions: Sequence[Mission | None]) -> str:
    """The failed runs grouped by setting, filter and place of the error, with the first
    failed mission's start (UTC for a geographic mission) and the first error's first line
    (:func:`_error_line`), as Markdown."""
    where = "error_where" if "error_where" in failed else "error"
    rows = []
    for (setting, name, place), group in failed.groupby(["setting", "filter", where], sort=False):
        first = group.iloc[0]
        index = int(first["mission"])
        mission = missions[index]
        start = "not sampled" if mission is None else _start_time(mission)
        rows.append(
            (setting, name, _error_line(str(place)), len(group), f"{index} ({start})",
             _error_line(str(first["error"])))
        )  # fmt: skip
    header = ["setting", "filter", "where", "failed runs", "first failed mission", "first error"]
    return markdown_table(header, rows)


def _stats_section(stats: pd.DataFrame) -> str:
    if stats.empty:
        return "## Statistics\n\nNo tests (no metric columns).\n"
    a, b, alpha = stats["filter_a"].iloc[0], stats["filter_b"].iloc[0], stats["alpha"].iloc[0]
    rows = []
    for r in stats.itertuples(index=False):
        paper = _paper_p(r.setting, r.metric, a, b) or _paper_p(r.setting, r.metric, b, a)
        if paper and not paper.startswith("n.s."):
            better = a if _paper_p(r.setting, r.metric, a, b) else b
            paper = f"{PAPER_LABELS.get(better, better)} better, {paper}"
        winner = {"a": a, "b": b}.get(r.better, "—")
        rows.append(
            (
                r.setting.upper(),
                METRICS[r.metric].label,
                f"{r.n_a} / {r.n_b}",
                _fmt_metric(r.metric, r.value_a),
                _fmt_metric(r.metric, r.value_b),
                f"{r.test} = {r.statistic:.3g}" if not math.isnan(r.statistic) else "n/a",
                f"{r.df:.3g}" if not math.isnan(r.df) else "—",
                _fmt_p(r.p_a_better),
                _fmt_p(r.p_b_better),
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


def _paper_code_section(results: pd.DataFrame, compare: tuple[str, str], alpha: float) -> str:
    """Table I again, from the same runs, with the metrics as the original notebooks
    computed them (:mod:`safeswarm.metrics_paper_code`, :mod:`analysis.paper_code`)."""
    if not has_paper_code(results):
        return ""
    kept = paper_code_results(results)
    summary_df = paper_code_summary(results)
    dropped = {
        setting: results[results["setting"] == setting]["mission"].nunique()
        - kept[kept["setting"] == setting]["mission"].nunique()
        for setting in results["setting"].unique()
    }
    return (
        "## Table I with the original notebooks' metrics\n\n"
        "The same runs, with Table I's metrics computed as the authors' notebooks computed "
        "them (`safeswarm/metrics_paper_code.py` gives each definition and its source): "
        "lambda2 and disconnection hourly on the graph of threshold R_com - eps with the "
        "notebook's degree distance (east-west gaps scaled by cos(lat) of the degrees read "
        "as radians), lambda2 the second smallest distinct eigenvalue, disconnected iff "
        "lambda2_min < 1e-20; IPM on the hysteresis graph by Simpson's rule; d_min(T) the "
        "mean over vessels of each vessel's minimum distance to the target; in HC-HC the "
        "missions where B did not bring every vessel to the target are dropped "
        f"({dropped.get('hc-hc', 0)} missions here; FC-HC: {dropped.get('fc-hc', 0)}, "
        "missions without a successful run of every filter). The summary is "
        "`summary_paper_code.csv`.\n\n"
        + table1_markdown(summary_df, compare_filters(kept, *compare, alpha=alpha))
        + "\n"
        + _outside_interval_table(summary_df)
        + "\n"
    )


#: Spec fields two runs must share for their mission i to be the same mission.
_SAME_MISSIONS = ("seed", "missions_file", "n_agents", "hours", "world", "swarm", "sim", "planner")


def _check_same_missions(run: Run, beside: Run) -> None:
    """:class:`AnalysisError` unless the two runs draw the same missions on the same world
    (the same seed, world, fleet size, duration, swarm, simulator and planner settings)."""
    a, b = run.spec.to_dict(), beside.spec.to_dict()
    differ = [key for key in _SAME_MISSIONS if a.get(key) != b.get(key)]
    if differ:
        raise AnalysisError(
            f"beside run {beside.root}: its study differs from {run.root} in {differ}, so its "
            "missions are not the same missions"
        )


def _beside_section(beside: Run, compare: tuple[str, str], alpha: float) -> str:
    """Table I of a second run of the same world and set-up (e.g. more filters on fewer
    missions), with its own tests."""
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


def _further_section(summary_df: pd.DataFrame) -> str:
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


def _figures_section(
    figures: Mapping[str, Sequence[Path]] | None, out_dir: Path, captions: Mapping[str, str]
) -> str:
    if figures is None:
        return "## Figures\n\nNo figures (made with `--no-figures`).\n"
    if not figures:
        return "## Figures\n\nThe figures module made no figures for this run.\n"
    parts = ["## Figures"]
    for key, paths in figures.items():
        caption = captions.get(key) or FIGURE_CAPTIONS.get(key) or key.replace("_", " ")
        rel = [Path(os.path.relpath(Path(p), out_dir)).as_posix() for p in paths]
        pngs = [r for r in rel if r.lower().endswith(".png")]
        others = [r for r in rel if not r.lower().endswith(".png")]
        for png in pngs:
            parts.append(f"![{caption}]({png})\n\n*{caption}*")
        if not pngs:
            parts.append(f"*{caption}*")
        if others:
            parts.append("Also: " + ", ".join(f"[{Path(o).name}]({o})" for o in others))
    return "\n\n".join(parts) + "\n"


def _per_setting(summary_df: pd.DataFrame, metric: Metric) -> dict[str, dict[str, float]]:
    """Setting -> filter -> the summary value of ``metric`` (NaN where the run lacks it)."""
    col = metric.summary_column
    out: dict[str, dict[str, float]] = {}
    for _, row in summary_df.iterrows():
        value = float(row[col]) if col in summary_df else math.nan
        out.setdefault(row["setting"], {})[row["filter"]] = value
    return out


def _lowest_collisions_text(summary_df: pd.DataFrame) -> str:
    """One sentence: per setting, the filters of this run at the lowest collision rate
    (:func:`_extreme_text`: ties as ties), the same filters Table I sets in bold."""
    metric = METRICS["collision"]
    parts = [
        f"{setting.upper()} {_extreme_text(values, metric, lower=True)}"
        for setting, values in _per_setting(summary_df, metric).items()
    ]
    return "Lowest collision rate among this run's filters: " + "; ".join(parts) + "."


def _reached_text(summary_df: pd.DataFrame) -> str:
    """The fraction of vessels that reached the target, per setting and filter, and a
    sentence for each safety filter more than :data:`REACHED_GAP` below B (passthrough);
    empty if the run has no reached fractions."""
    metric = ALL_METRICS["reached_fraction"]
    per_setting = _per_setting(summary_df, metric)
    if all(math.isnan(v) for values in per_setting.values() for v in values.values()):
        return ""
    lines = [
        "\n**The mission cost the paper's table does not show.** Table I gives d_min(T), how "
        "close the fleet came to the target, not how many of its vessels reached it. The "
        "mean fraction of a fleet's vessels that entered the target:\n"
    ]
    for setting, values in per_setting.items():
        shown = ", ".join(f"{_filter_name(f)} {format_value(v, metric)}" for f, v in values.items())
        lines.append(f"- {setting.upper()}: {shown}.")
        base = values.get("passthrough", math.nan)
        for f, v in values.items():
            if f == "passthrough" or math.isnan(base) or math.isnan(v) or base - v <= REACHED_GAP:
                continue
            lines[-1] += (
                f" {_filter_name(f)} brings {100.0 * (base - v):.1f} percentage points fewer "
                f"of its vessels to the target than B ({format_value(v, metric)} against "
                f"{format_value(base, metric)}, {100.0 * v / base:.0f} % of B's)."
            )
    return "\n".join(lines)


def _claims_section(claims: pd.DataFrame, alpha: float, summary_df: pd.DataFrame) -> str:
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


def _outside_interval_table(summary_df: pd.DataFrame) -> str:
    """The Table I cells whose published value lies outside our 95 % interval, as markdown.

    Rates use the Wilson score interval, means mean ± t(0.975, n - 1) SEM
    (:func:`cell_interval`); each cell of ``summary_df`` with a paper counterpart is
    counted inside, outside or undefined (n < 2).
    """
    paper = paper_table().set_index(["setting", "filter"])
    rows, inside, undefined = [], 0, 0
    for _, row in summary_df.iterrows():
        key = (row["setting"], row["filter"])
        if key not in paper.index:
            continue
        for c in TABLE1_COLUMNS:
            low, high = cell_interval(row, c)
            theirs = float(paper.at[key, c.summary_column])
            if math.isnan(low):
                undefined += 1
                continue
            if low <= theirs <= high:
                inside += 1
                continue
            rows.append(
                (
                    row["setting"].upper(),
                    f"`{row['filter']}` ({PAPER_LABELS[row['filter']]})",
                    c.markdown,
                    f"{format_value(row[c.summary_column], c)} "
                    f"[{format_value(low, c)}, {format_value(high, c)}]",
                    format_value(theirs, c),
                )
            )
    head = (
        f"\nTable I cells whose published value lies outside our 95 % confidence interval "
        f"({len(rows)} cells; {inside} inside; {undefined} without an interval, n < 2). "
        "Rates: Wilson interval; means: mean ± t(0.975, n - 1) SEM; an interval of zero "
        "width where all our runs gave the same value.\n"
    )
    if not rows:
        return head + "\n- none"
    header = ["setting", "filter", "column", "ours [95 % CI]", "paper"]
    return head + "\n" + markdown_table(header, rows)


def _differences_section(run: Run, summary_df: pd.DataFrame, claims: pd.DataFrame) -> str:
    spec = run.spec
    n_missions = run.results["mission"].nunique()
    setup = []
    if n_missions != PAPER_N_MISSIONS:
        setup.append(f"{n_missions} missions instead of {PAPER_N_MISSIONS}")
    if spec.n_agents != 30:
        setup.append(f"fleets of {spec.n_agents} vessels instead of 30")
    if spec.hours != 144.0:
        setup.append(f"missions of {spec.hours} h instead of 144 h")
    world = spec.world.name
    setup.append(
        f"world `{world}` instead of the Gulf of Mexico with HYCOM truth and Copernicus "
        "forecasts" + (" (a synthetic stand-in)" if "gulf" in world else "")
    )
    if spec.sim.dt != 600.0:
        setup.append(f"time step {spec.sim.dt} s instead of 600 s")
    lines = ["## Where our numbers differ from the paper's\n", "Set-up differences:\n"]
    lines += [f"- {s}" for s in setup]
    bad = claims[claims["agree"] == "no"]
    lines.append(
        f"\nClaims of the paper that our numbers do not reproduce ({len(bad)} of {len(claims)}):\n"
    )
    lines += [
        f"- {r.claim} ({r.setting.upper()}): ours {r.ours_detail}"
        for r in bad.itertuples(index=False)
    ] or ["- none"]
    lines.append(_outside_interval_table(summary_df))
    reached = _reached_text(summary_df)
    if reached:
        lines.append(reached)
    if spec.n_agents != 30:
        lines.append(
            f"\nlambda2_min (the Fiedler value of the unweighted graph) grows with the fleet "
            f"size and the density of the graph: with {spec.n_agents} vessels instead "
            "of 30 compare it between filters, not with the paper's values."
        )
    if n_missions < PAPER_N_MISSIONS:
        lines.append(
            f"\nWith {n_missions} missions against the paper's {PAPER_N_MISSIONS}, our "
            "intervals are wide and our tests weak: a claim we do not reproduce at this size "
            "is not evidence against the paper unless the interval excludes its value."
        )
    return "\n".join(lines) + "\n"


def regenerate_command(
    run_dir: str | Path,
    out_dir: str | Path,
    *,
    compare: tuple[str, str] = ("lisic", "reactive"),
    alpha: float = 0.05,
    discussion: str | Path | None = None,
    figures: bool = True,
    formats: Sequence[str] = ("png",),
) -> str:
    """The ``safeswarm analyse`` command line that writes this report."""
    argv = ["safeswarm", "analyse", str(run_dir), "--out", str(out_dir)]
    argv += ["--compare", ",".join(compare), "--alpha", f"{alpha:g}"]
    if isinstance(discussion, Path):
        argv += ["--discussion", str(discussion)]
    if not figures:
        argv.append("--no-figures")
    elif tuple(formats) != ("png",):
        argv += ["--formats", ",".join(formats)]
    return shlex.join(argv)


def write_report(
    run: Run | str | Path,
    out_dir: str | Path,
    figures: dict[str, list[Path]] | None = None,
    discussion: str | Path | None = None,
    *,
    compare: tuple[str, str] = ("lisic", "reactive"),
    alpha: float = 0.05,
    captions: Mapping[str, str] | None = None,
    command: str | None = None,
    beside: Run | str | Path | None = None,
) -> Path:
    """Write ``out_dir/README.md``, the reproduction report of a run directory.

    Parameters
    ----------
    run : Run or path
        A finished run directory (opened with :meth:`safeswarm.experiment.Run.open`).
    out_dir : path
        Where the report goes (created); figure links are relative to it.
    figures : dict of str to list of Path, optional
        Figure key -> files (from :func:`analysis.figures.make_figures`); PNGs are shown,
        other formats linked. None: the report says figures were skipped.
    discussion : str or Path, optional
        Free text: a :class:`~pathlib.Path` is read and included verbatim, a ``str`` is the
        text itself.
    compare : (str, str)
        The tested pair (filter keys), default LISIC against RC as the paper.
    alpha : float
        Significance level of the one-sided tests.
    captions : mapping, optional
        Figure key -> one-line caption (default: :data:`FIGURE_CAPTIONS`, else the key).
    command : str, optional
        The command line shown under "Regenerate" (default: :func:`regenerate_command`).
    beside : Run or path, optional
        A second finished run directory of the same world (e.g. further filters on the
        first missions), shown in its own section with its Table I.

    Returns
    -------
    Path
        The written ``README.md``.

    Raises
    ------
    StudyError
        Not a run directory, or one whose study has not finished.
    AnalysisError
        Unknown filter in ``compare``, unreadable discussion file.
    """
    run = run if isinstance(run, Run) else Run.open(run)
    if beside is not None:
        beside = beside if isinstance(beside, Run) else Run.open(beside)
        _check_same_missions(run, beside)
    out = Path(out_dir)
    stats = compare_filters(run.results, *compare, alpha=alpha)
    summary_df = summary(run.results)
    claims = check_claims(run.results, alpha=alpha)
    if isinstance(discussion, Path):
        try:
            discussion_text = discussion.read_text()
        except OSError as err:
            raise AnalysisError(f"discussion file {discussion}: {err.strerror}") from err
    else:
        discussion_text = discussion
    if command is None:
        command = regenerate_command(
            run.root, out_dir, compare=compare, alpha=alpha, discussion=discussion,
            figures=figures is not None,
        )  # fmt: skip
    sections = [
        f"# Reproduction of the paper's Table I from `{run.root}`\n\n"
        f"Generated from the run directory `{run.root}` by `{command}`. "
        f"The paper is {PAPER_CITATION} (Table I, Sec. V-B and V-C); B = `passthrough`, "
        "RC = `reactive`, LISIC = `lisic`.\n",
        _setup_section(run),
        "## Table I: ours beside the paper's\n\n" + table1_markdown(summary_df, stats),
        _stats_section(stats),
        _paper_code_section(run.results, compare, alpha),
        _beside_section(beside, compare, alpha) if beside is not None else "",
        _further_section(summary_df),
        _figures_section(figures, out, captions or {}),
        _claims_section(claims, alpha, summary_df),
        _differences_section(run, summary_df, claims),
        "## Discussion\n\n"
        + (discussion_text.rstrip() + "\n" if discussion_text else "(none given)\n"),
        "## Regenerate\n\n```bash\n" + command + "\n```\n",
    ]
    out.mkdir(parents=True, exist_ok=True)
    write_paper_code_summary(run.results, out)  # summary_paper_code.csv, if the runs have it
    path = out / "README.md"
    path.write_text("\n".join(section for section in sections if section))
    return path
