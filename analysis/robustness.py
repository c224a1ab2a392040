"""The robustness report of a study with fault levels (``[[faults]]``, :mod:`safeswarm.faults`).

A fault study runs every mission x setting x filter once per fault level; its rows carry the
level's key in the ``fault`` column. Table I would mix the levels, so such a run gets its own
report, written by :func:`write_robustness_report` (what ``safeswarm analyse`` does on a fault
study): the command that regenerates it, the verdicts of the hypotheses its spec declares
(:mod:`safeswarm.analysis.hypotheses`: between layers, under one fault level), the set-up with
each level's parameters, the table as Markdown (:func:`robustness_markdown`), the figure, one
sentence per level against the baseline level (:func:`level_sentence`, baseline
:func:`default_baseline`; exploratory, paired, Holm over the family), and a discussion.

The numbers are :mod:`safeswarm.analysis.robustness_tables`: :func:`robustness_table` (rates and
means per setting, fault level and filter), :func:`fig_robustness` (rates against the fault level)
and :func:`level_comparisons` (each level against the baseline level, paired by mission), with
:data:`RATES` and :data:`NOT_SEEN`; they are importable from here too.
"""

from __future__ import annotations

import math
import shlex
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from safeswarm.analysis.hypotheses import hypotheses_markdown, judge_run
from safeswarm.analysis.report_text import figure_links, filter_text, world_text
from safeswarm.analysis.robustness_tables import (
    NOT_SEEN,
    RATES,
    fig_robustness,
    level_comparisons,
    robustness_table,
)
from safeswarm.analysis.stats import AnalysisError
from safeswarm.analysis.tables import markdown_table
from safeswarm.experiment import Run
from safeswarm.experiment.provenance import format_provenance
from safeswarm.experiment.rundir.results import FAULT_COLUMN
from safeswarm.viz import save_figure

__all__ = [
    "NOT_SEEN",
    "RATES",
    "default_baseline",
    "fault_kinds",
    "fig_robustness",
    "level_comparisons",
    "level_sentence",
    "regenerate_command",
    "robustness_markdown",
    "robustness_table",
    "write_robustness_report",
]

# --------------------------------------------------------------------------- sentences


def _percent(rate: float, lo: float, hi: float) -> str:
    return f"{100 * rate:.1f} % [{100 * lo:.1f}, {100 * hi:.1f} %]"


def _test_text(row: Any, alpha: float) -> str:
    """The paired test's numbers of one comparison row, or why there is none."""
    if row.note:
        return f"no test: {row.note}"
    d = (f"D = {100 * row.difference:+.1f} pt [{100 * row.diff_lo:+.1f}, {100 * row.diff_hi:+.1f}]"
         f", {row.discordant_level}/{row.discordant_base} discordant")  # fmt: skip
    verdict = f" < α = {alpha:g}" if row.higher else ""
    return f"{d}, p = {row.p_higher:.2g}, Holm {row.p_holm:.2g}{verdict}"


def level_sentence(rows: pd.DataFrame, baseline_text: str, alpha: float = 0.05) -> str:
    """One sentence on one (setting, filter, fault level) against the baseline.

    From its rows of :func:`level_comparisons` (one per rate, in :data:`RATES` order), e.g.
    "Under `gnss`, `lisic` disconnects in 12.0 % [5.4, 24.3 %] of 50 missions against 4.0 %
    [1.1, 13.5 %] without faults (D = +8.0 pt [+0.9, +17.6], 5/1 discordant, p = 0.11, Holm 1),
    and collides in ..."; brackets: Wilson intervals of the rates, the Newcombe interval of the
    paired difference D; p the one-sided exact McNemar p-value of a higher rate under the
    level, Holm its adjustment over the report's family (marked below ``alpha``). A level the
    filter does not see gets one sentence saying so.
    """
    first = rows.iloc[0]
    head = f"Under `{first[FAULT_COLUMN]}`, `{first['filter']}` "
    if first["note"] == NOT_SEEN:
        return head + f"is not tested ({NOT_SEEN})."
    parts = []
    for i, row in enumerate(rows.itertuples(index=False)):
        verb = RATES[row.metric][0]
        of = f" of {row.n} missions" if i == 0 else ""
        against = f" {baseline_text}" if i == 0 else ""
        parts.append(
            f"{verb} in {_percent(row.rate, row.lo, row.hi)}{of} against "
            f"{_percent(row.base_rate, row.base_lo, row.base_hi)}{against} "
            f"({_test_text(row, alpha)})"
        )
    return head + ", and ".join(parts) + "."


# --------------------------------------------------------------------------- report


def default_baseline(levels: Sequence[str]) -> str:
    """The level compared against by default: ``none`` if there is one, else the first."""
    return "none" if "none" in levels else levels[0]


def fault_kinds(run: Run) -> list[frozenset[str]]:
    """The set of fault kinds of each of the run's fault levels, in the spec's order."""
    return [frozenset(f.kind for f in level.faults.faults) for level in run.spec.faults]


def regenerate_command(
    run_dir: str | Path,
    out_dir: str | Path,
    *,
    alpha: float = 0.05,
    baseline: str | None = None,
    discussion: str | Path | None = None,
    figures: bool = True,
    formats: Sequence[str] = ("png", "pdf"),
) -> str:
    """The ``safeswarm analyse`` command line that writes this robustness report."""
    argv = ["safeswarm", "analyse", str(run_dir), "--out", str(out_dir), "--alpha", f"{alpha:g}"]
    if baseline is not None:
        argv += ["--baseline", baseline]
    if isinstance(discussion, Path):
        argv += ["--discussion", str(discussion)]
    if not figures:
        argv.append("--no-figures")
    elif tuple(formats) != ("png", "pdf"):
        argv += ["--formats", ",".join(formats)]
    return shlex.join(argv)


def _setup_section(run: Run, results: pd.DataFrame) -> str:
    spec = run.spec
    filters = [filter_text(f) for f in spec.filters]
    missions = f"{results['mission'].nunique()} (seed {spec.seed})"
    rows = [
        ("world", world_text(spec.world)),
        ("missions", missions + (f", from {spec.missions_file}" if spec.missions_file else "")),
        ("fleet size", f"{spec.n_agents} vessels"),
        ("duration", f"{spec.hours} h"),
        ("time step", f"{spec.sim.dt} s (substep {spec.sim.substep} s)"),
        ("settings", ", ".join(spec.settings)),
        ("filters", "; ".join(filters)),
        ("swarm", ", ".join(f"{k} {v}" for k, v in spec.swarm.to_dict().items())),
    ]
    levels = [
        (f"`{level.key}`",
         "; ".join(f"{kind}: " + ", ".join(f"{k} = {v}" for k, v in params.items())
                   for kind, params in level.faults.to_dict().items()) or "no faults")
        for level in spec.faults
    ]  # fmt: skip
    failed = int((results["error"].fillna("").astype(str) != "").sum())
    return (
        "## Set-up\n\n" + markdown_table(["", "this run"], rows)
        + "\n### Fault levels\n\nParameters as in `safeswarm.faults` (SI units: m, s, rad/s); "
        "level j of mission i draws its faults from `default_rng([seed, i, 2, j])`, the same "
        "for every setting and filter. A link can be dropped only within R_com, judged on "
        "the true positions; under position noise a dropped pair is therefore truly in range "
        "(the filters treat it as unseen and do not use that). Stale views are clamped at t0: "
        "for the first k steps the others are seen at their start positions.\n\n"
        + markdown_table(["level", "faults"], levels)
        + f"\nRuns: {len(results)} (mission x setting x fault level x filter), {failed} failed "
        "(counted in the table, left out of every statistic).\n"
        + "\nWhere the rows were computed (`provenance.json`):\n\n"
        + markdown_table(["", "this run"], format_provenance(run.provenance))
    )  # fmt: skip


def robustness_markdown(table: pd.DataFrame) -> str:
    """:func:`robustness_table` as Markdown.

    Counts with rates and Wilson intervals in percent, d_min(T) in km with its SEM, the reached
    fraction in percent; em dash where n = 0.
    """

    def rate(row: pd.Series, col: str) -> str:
        if row["n"] == 0:
            return "—"
        interval = _percent(row[f"{col}_rate"], row[f"{col}_lo"], row[f"{col}_hi"])
        return f"{row[f'{col}s']} ({interval})"

    def number(value: float, text: str) -> str:
        return "—" if math.isnan(value) else text

    rows = [
        (r["setting"].upper(), f"`{r[FAULT_COLUMN]}`", f"`{r['filter']}`",
         f"{r['n']}" + (f" ({r['n_failed']} failed)" if r["n_failed"] else ""),
         rate(r, "disconnection"), rate(r, "collision"),
         number(r["dmin_km_mean"], f"{r['dmin_km_mean']:.2f} ± {r['dmin_km_sem']:.2f}"),
         number(r["reached_fraction_mean"], f"{100 * r['reached_fraction_mean']:.1f} %"))
        for _, r in table.iterrows()
    ]  # fmt: skip
    header = ["setting", "fault level", "filter", "missions", "disconnections (95 % CI)",
              "collisions (95 % CI)", "mean d_min(T) ± SEM [km]", "mean reached"]  # fmt: skip
    return markdown_table(header, rows)


def _comparisons_section(
    comparisons: pd.DataFrame, baseline: str, baseline_text: str, alpha: float
) -> str:
    tested = int(comparisons["p_higher"].notna().sum()) if len(comparisons) else 0
    unseen = comparisons.loc[comparisons["note"] == NOT_SEEN, ["setting", "filter", FAULT_COLUMN]]
    unseen_text = ", ".join(
        f"`{k}` under `{lv}`" for _, k, lv in unseen.drop_duplicates().itertuples(index=False)
    )
    parts = [
        f"## Each fault level against `{baseline}` (exploratory)\n\n"
        f"Paired by mission: each filter flies the same missions under every level. D: the "
        f"paired difference of the rates (level - {baseline_text}) with its "
        f"{100 * (1 - alpha):g} % Newcombe interval, and the discordant missions (the event "
        f"only under the level / only {baseline_text}); p: one-sided exact McNemar test of a "
        f"higher rate under the level; Holm: its adjustment over the family of the "
        f"{tested} tests of this section, marked where below α = {alpha:g}; brackets after a "
        f"rate: its {100 * (1 - alpha):g} % Wilson interval."
        + (
            f" Not tested, because the filter does not see the fault (its rows do not change): "
            f"{unseen_text}."
            if unseen_text
            else ""
        )
    ]
    if comparisons.empty:
        return parts[0] + " The study has no other level.\n"
    for setting, block in comparisons.groupby("setting", sort=False):
        lines = [f"### {setting.upper()}", ""]
        for key, by_filter in block.groupby("filter", sort=False):
            lines.append(f"`{key}`:\n")
            for _, rows in by_filter.groupby(FAULT_COLUMN, sort=False):
                lines.append("- " + level_sentence(rows, baseline_text, alpha))
            lines.append("")
        parts.append("\n".join(lines))
    return "\n\n".join(parts) + "\n"


def write_robustness_report(
    run: Run | str | Path,
    out_dir: str | Path,
    *,
    alpha: float = 0.05,
    baseline: str | None = None,
    figures: bool = True,
    formats: Sequence[str] = ("png", "pdf"),
    discussion: str | Path | None = None,
    command: str | None = None,
) -> Path:
    """Write the robustness report of a fault study into ``out_dir``.

    Files: ``robustness.csv`` (:func:`robustness_table`), ``level_comparisons.csv``
    (:func:`level_comparisons`), ``hypotheses.csv`` and ``hypotheses.md`` where the spec declares
    hypotheses (:func:`~safeswarm.analysis.hypotheses.judge_run`), ``figures/robustness.<format>``
    (:func:`fig_robustness`, unless ``figures`` is False) and ``README.md``: the command
    that regenerates it (``command``, default :func:`regenerate_command`), the verdicts, the
    set-up with each fault level's parameters, the table, the figure, and per setting and filter one
    sentence per fault level against ``baseline`` (:func:`level_comparisons`, default
    :func:`default_baseline`), then ``discussion`` (a Path is read, a str is the text).

    Returns
    -------
    Path
        The written ``README.md``.

    Raises
    ------
    AnalysisError
        Not a study with fault levels, ``alpha`` not in (0, 0.5), an unknown baseline, or
        an unreadable discussion file.
    StudyError
        Not a run directory, or one whose study has not finished.
    """
    if not 0 < alpha < 0.5:
        raise AnalysisError(f"alpha must be in (0, 0.5), got {alpha!r}")
    run = run if isinstance(run, Run) else Run.open(run)
    if not run.spec.faults:
        raise AnalysisError(f"{run.root}: not a study with fault levels (no [[faults]])")
    results = run.results
    levels = [level.key for level in run.spec.faults]
    chosen = default_baseline(levels) if baseline is None else baseline
    table = robustness_table(results, alpha, levels=levels)
    comparisons = level_comparisons(results, chosen, alpha, levels=levels)  # checks the baseline
    if isinstance(discussion, Path):
        try:
            discussion = discussion.read_text()
        except OSError as err:
            raise AnalysisError(f"--discussion: cannot read {discussion}: {err}") from err
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "robustness.csv", index=False)
    comparisons.to_csv(out / "level_comparisons.csv", index=False)
    declared = ""
    if run.spec.hypotheses:
        verdicts = judge_run(run)
        verdicts.to_csv(out / "hypotheses.csv", index=False)
        (out / "hypotheses.md").write_text(hypotheses_markdown(verdicts))
        declared = ("## Declared hypotheses (confirmatory)\n\nDeclared in the study's spec "
                    "before its first mission (`spec.json`); candidate and baseline compared "
                    "under the same fault level on the same missions.\n\n"
                    + hypotheses_markdown(verdicts))  # fmt: skip
    figure = "No figure (made with `--no-figures`).\n"
    if figures:
        fig = fig_robustness(results, levels=levels, kinds=fault_kinds(run), alpha=alpha)
        paths = [save_figure(fig, out / "figures" / f"robustness.{fmt}") for fmt in formats]
        pngs, others = figure_links(paths, out)
        caption = ("Disconnection and collision rates per fault level, filter and setting "
                   f"({100 * (1 - alpha):g} % Wilson intervals); lines join levels of the same "
                   "fault kinds.")  # fmt: skip
        figure = "".join(f"![{caption}]({p})\n\n" for p in pngs) + f"*{caption}*\n"
        figure += ("\nAlso: " + ", ".join(f"[{Path(o).name}]({o})" for o in others) + "\n"
                   if others else "")  # fmt: skip
    if command is None:
        command = regenerate_command(
            run.root, out, alpha=alpha, baseline=baseline, discussion=discussion,
            figures=figures, formats=formats,
        )  # fmt: skip
    without = not run.spec.faults[levels.index(chosen)].faults
    baseline_text = "without faults" if without else f"under `{chosen}`"
    sections = [
        f"# Robustness to faults: `{run.root}`\n\n"
        f"Generated from the run directory `{run.root}` by `{command}`. A study with fault "
        "levels (`[[faults]]`): every mission x setting x filter ran once per level; "
        f"each level is compared with `{chosen}` per setting and filter.\n",
        *([declared] if declared else []),
        _setup_section(run, results),
        "## Rates and distances per fault level\n\n" + robustness_markdown(table),
        "## Figure\n\n" + figure,
        _comparisons_section(comparisons, chosen, baseline_text, alpha),
    ]
    if discussion:
        sections.append("## Discussion\n\n" + str(discussion).rstrip() + "\n")
    path = out / "README.md"
    path.write_text("\n".join(sections))
    return path
