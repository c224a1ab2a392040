"""The report's section on where a run's numbers differ from the paper's.

:func:`differences_section` lists the set-up differences (missions, fleet size, duration,
world, time step), the claims our numbers do not reproduce (:mod:`safeswarm.analysis.claims`), the
Table I cells whose published value lies outside our 95 % interval
(:func:`outside_interval_table`) and the mean reached fractions the paper's table does not
show. The intervals are those of :func:`safeswarm.analysis.stats.cell_interval`: for a rate k / n
the Wilson score interval

    (p + z^2/(2n) -+ z sqrt(p (1 - p)/n + z^2/(4n^2))) / (1 + z^2/n),   z = 1.96,

for a mean m +- t(0.975, n - 1) SEM.
"""

from __future__ import annotations

import math

import pandas as pd

from safeswarm.analysis.paper_numbers import PAPER_LABELS, PAPER_N_MISSIONS, paper_table
from safeswarm.analysis.report_text import filter_name, per_setting
from safeswarm.analysis.stats import cell_interval
from safeswarm.analysis.tables import TABLE1_COLUMNS, format_value, markdown_table
from safeswarm.evaluation.metrics import METRICS as ALL_METRICS
from safeswarm.experiment import Run

__all__ = ["REACHED_GAP", "differences_section", "outside_interval_table"]

#: A safety filter whose mean reached fraction lies more than this (a fraction of the fleet,
#: 0.05 = 5 percentage points) below B's gets its own sentence in the report.
REACHED_GAP = 0.05


def _reached_text(summary_df: pd.DataFrame) -> str:
    """The fraction of vessels that reached the target, per setting and filter, and notes.

    A sentence for each safety filter more than :data:`REACHED_GAP` below B (passthrough); empty if
    the run has no reached fractions.
    """
    metric = ALL_METRICS["reached_fraction"]
    by_setting = per_setting(summary_df, metric)
    if all(math.isnan(v) for values in by_setting.values() for v in values.values()):
        return ""
    lines = [
        "\n**The mission cost the paper's table does not show.** Table I gives d_min(T), how "
        "close the fleet came to the target, not how many of its vessels reached it. The "
        "mean fraction of a fleet's vessels that entered the target:\n"
    ]
    for setting, values in by_setting.items():
        shown = ", ".join(f"{filter_name(f)} {format_value(v, metric)}" for f, v in values.items())
        lines.append(f"- {setting.upper()}: {shown}.")
        base = values.get("passthrough", math.nan)
        for f, v in values.items():
            if f == "passthrough" or math.isnan(base) or math.isnan(v) or base - v <= REACHED_GAP:
                continue
            lines[-1] += (
                f" {filter_name(f)} brings {100.0 * (base - v):.1f} percentage points fewer "
                f"of its vessels to the target than B ({format_value(v, metric)} against "
                f"{format_value(base, metric)}, {100.0 * v / base:.0f} % of B's)."
            )
    return "\n".join(lines)


def outside_interval_table(summary_df: pd.DataFrame) -> str:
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


def differences_section(run: Run, summary_df: pd.DataFrame, claims: pd.DataFrame) -> str:
    """The "Where our numbers differ from the paper's" section (see the module doc)."""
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
    lines.append(outside_interval_table(summary_df))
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
