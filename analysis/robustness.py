"""The robustness report of a study with fault levels (``[[faults]]``, :mod:`safeswarm.faults`).

A fault study runs every mission x setting x filter once per fault level; its rows carry the
level's key in the ``fault`` column. Table I would mix the levels, so such a run gets its own
report: :func:`robustness_table` (rates and means per setting, fault level and filter),
:func:`fig_robustness` (rates against the fault level) and :func:`level_comparisons` (each
level against the baseline level, one-sided), all written by :func:`write_robustness_report`.

One figure per study, not one per fault kind: a level may combine kinds (noise with
failures), so the levels are a categorical axis in the order the spec lists them. Lines
join consecutive levels only where they are of the same kinds (the baseline without faults
joins the next level of any kind), so that a line reads as a trend in one kind's severity
when the spec orders that kind's levels by it.

Rates (disconnection, collision) are fractions k / n of the n successful runs of a group
(non-empty ``error``: left out of every statistic), with the Wilson score interval
(:func:`analysis.stats.wilson_interval`); d_min(T) is the mean in km with its standard error
(:func:`analysis.figures.dmin_km_mean_sem`, as in the trade-off figure).
"""

from __future__ import annotations

import itertools
import math
import os
import re
import shlex
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from analysis.figures import dmin_km_mean_sem, ok_rows
from analysis.stats import AnalysisError, proportion_test, wilson_interval
from analysis.tables import markdown_table
from safeswarm.experiment import Run
from safeswarm.experiment.results import FAULT_COLUMN
from safeswarm.experiment.spec import SETTINGS
from safeswarm.metrics import METRICS
from safeswarm.plotting import OKABE_ITO, save_figure

__all__ = [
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

#: The rates of the report: results column -> (verb of the sentences, panel row label).
RATES: dict[str, tuple[str, str]] = {
    c: (verb, f"{METRICS[c].axis_label(summary=True)} [fraction of missions]")
    for c, verb in (("disconnection", "disconnects"), ("collision", "collides"))
}
#: Filter colours as in :mod:`analysis.figures` (Okabe–Ito, by order of first appearance).
_FILTER_COLORS = OKABE_ITO[:7]
_MARKERS = ("o", "s", "^", "D", "v", "P", "X")


def _levels(results: pd.DataFrame, levels: Sequence[str] | None) -> list[str]:
    """The fault levels in the given order (default: order of first appearance)."""
    if FAULT_COLUMN not in results:
        raise AnalysisError(f"not a study with fault levels: the results have no {FAULT_COLUMN!r}")
    present = list(dict.fromkeys(results[FAULT_COLUMN].astype(str)))
    if levels is None:
        return present
    levels = list(levels)
    if sorted(levels) != sorted(present):
        raise AnalysisError(f"fault levels {levels} are not those of the results: {present}")
    return levels


def robustness_table(
    results: pd.DataFrame, alpha: float = 0.05, *, levels: Sequence[str] | None = None
) -> pd.DataFrame:
    """Rates and means per (setting, fault level, filter).

    Per group: ``n`` successful runs (``n_failed`` others); for each rate of :data:`RATES`
    the count k (``disconnections``, ``collisions``), ``<rate>_rate`` = k / n and its Wilson
    interval [``<rate>_lo``, ``<rate>_hi``] at level 1 - ``alpha`` (NaN for n = 0);
    ``dmin_km_mean`` and ``dmin_km_sem`` (s / sqrt(m) of the m finite d_min(T) values, km);
    ``reached_fraction_mean``, the mean fraction of the fleet in the target. Rows: settings
    in :data:`~safeswarm.experiment.spec.SETTINGS` order, then ``levels`` (default: order of
    first appearance), then filters in order of first appearance.

    Raises
    ------
    AnalysisError
        No ``fault`` column, ``levels`` not those of the results, a missing column, or a
        successful run without a disconnection or collision value.
    """
    order = _levels(results, levels)
    missing = [c for c in ("setting", "filter", *RATES, "dmin_target", "reached_fraction")
               if c not in results]  # fmt: skip
    if missing:
        raise AnalysisError(f"robustness: the results have no column(s) {missing}")
    ok = ok_rows(results)
    filters = list(dict.fromkeys(results["filter"].astype(str)))
    present = set(results["setting"])
    settings = [s for s in SETTINGS if s in present] + sorted(present - set(SETTINGS))
    rows = []
    for setting in settings:
        for level in order:
            for key in filters:
                here = (results["setting"] == setting) & (results[FAULT_COLUMN] == level)
                here &= results["filter"] == key
                g = ok[here.loc[ok.index]]
                row = {"setting": setting, FAULT_COLUMN: level, "filter": key,
                       "n": len(g), "n_failed": int(here.sum()) - len(g)}  # fmt: skip
                for col in RATES:
                    if g[col].isna().any():
                        raise AnalysisError(
                            f"robustness: successful runs without {col!r} in {setting}, "
                            f"{level}, {key}"
                        )
                    k = int(g[col].astype(bool).sum())
                    lo, hi = wilson_interval(k, len(g), alpha) if len(g) else (math.nan,) * 2
                    row |= {f"{col}s": k, f"{col}_rate": k / len(g) if len(g) else math.nan,
                            f"{col}_lo": lo, f"{col}_hi": hi}  # fmt: skip
                mean, sem, _ = dmin_km_mean_sem(g)
                reached = g["reached_fraction"].astype(float).mean()
                row |= {"dmin_km_mean": mean, "dmin_km_sem": sem, "reached_fraction_mean": reached}
                rows.append(row)
    return pd.DataFrame(rows)


def _joined(kinds: Sequence[frozenset[str]] | None, n: int) -> list[bool]:
    """Whether level i is joined to level i + 1: same kinds, or i without faults (all
    joined for ``kinds`` None)."""
    if kinds is None:
        return [True] * max(n - 1, 0)
    if len(kinds) != n:
        raise ValueError(f"fig_robustness: {len(kinds)} kinds for {n} fault levels")
    return [not a or a == b for a, b in itertools.pairwise(kinds)]


def _broken_line(x: np.ndarray, y: np.ndarray, joined: Sequence[bool]) -> tuple[list, list]:
    """x, y with a NaN point between the levels that are not joined (a gap in the line)."""
    xs, ys = [x[0]], [y[0]]
    for j, join in enumerate(joined, start=1):
        if not join:
            xs, ys = [*xs, np.nan], [*ys, np.nan]
        xs, ys = [*xs, x[j]], [*ys, y[j]]
    return xs, ys


def _tick_label(key: str, width: int = 20) -> str:
    """A level key broken after '_' or '+' into lines of at most ``width`` characters
    (a longer piece stays whole); joining the lines gives the key back."""
    lines = [""]
    for piece in re.split(r"(?<=[_+])", key):
        if lines[-1] and len(lines[-1]) + len(piece) > width:
            lines.append("")
        lines[-1] += piece
    return "\n".join(lines)


def fig_robustness(
    results: pd.DataFrame,
    *,
    levels: Sequence[str] | None = None,
    kinds: Sequence[frozenset[str]] | None = None,
    alpha: float = 0.05,
) -> Figure:
    """Disconnection rate (top row) and collision rate (bottom row) against the fault level.

    One column per setting; x: the fault levels (categorical, in ``levels`` order, labelled
    by their keys, broken after '_' when long); per filter, markers with the Wilson interval
    at level 1 - ``alpha`` of each rate (an errorbar container labelled with the filter's
    key) and a line (gid ``"<rate>|<setting>|<filter>"``) joining consecutive levels of the
    same ``kinds`` (per level, its set of fault kinds, e.g. :func:`fault_kinds`; the empty
    set, no faults, joins the next level; None: every level joined). Filters are dodged by
    a few hundredths along x so that equal rates stay apart. y from 0, shared along a row.
    """
    table = robustness_table(results, alpha, levels=levels)
    order = list(dict.fromkeys(table[FAULT_COLUMN]))
    filters, settings = list(dict.fromkeys(table["filter"])), list(dict.fromkeys(table["setting"]))
    joined = _joined(kinds, len(order))
    dodge = 0.06 * (np.arange(len(filters)) - (len(filters) - 1) / 2)
    x = np.arange(len(order), dtype=float)
    width = max(4.5, 1.1 * len(order) + 1.5) * len(settings) + 1.5
    fig = Figure(figsize=(width, 7.5), layout="constrained")
    axes = fig.subplots(len(RATES), len(settings), squeeze=False, sharex=True, sharey="row")
    for r, (col, (_, ylabel)) in enumerate(RATES.items()):
        top = float(table[f"{col}_hi"].max()) if table[f"{col}_hi"].notna().any() else 1.0
        axes[r, 0].set_ylim(0.0, min(1.02, 1.08 * max(top, 0.02)))  # the row shares y
        for c, setting in enumerate(settings):
            ax = axes[r, c]
            block = table[table["setting"] == setting]
            for i, key in enumerate(filters):
                g = block[block["filter"] == key].set_index(FAULT_COLUMN).loc[order]
                rate, lo, hi = (g[f"{col}_{s}"].to_numpy(float) for s in ("rate", "lo", "hi"))
                color, xi = _FILTER_COLORS[i % len(_FILTER_COLORS)], x + dodge[i]
                ax.errorbar(
                    xi, rate, yerr=[rate - lo, hi - rate], color=color, ls="none", ms=7,
                    marker=_MARKERS[i % len(_MARKERS)], capsize=3, lw=1.2, label=key,
                    clip_on=False, zorder=3,
                )  # fmt: skip
                ax.plot(*_broken_line(xi, rate, joined), color=color, lw=1.5, alpha=0.8,
                        gid=f"{col}|{setting}|{key}", clip_on=False)  # fmt: skip
            ax.grid(alpha=0.3)
            if c == 0:
                ax.set_ylabel(f"{ylabel}\n({100 * (1 - alpha):g} % Wilson intervals)")
            if r == 0:
                n = block["n"]
                runs = f"{n.min()}" if n.min() == n.max() else f"{n.min()}–{n.max()}"
                ax.set_title(f"{setting.upper()}: {runs} missions per point")
    for ax in axes[-1]:
        ax.set_xticks(x, [_tick_label(k) for k in order], fontsize=8)
        ax.set(xlim=(-0.4, len(order) - 0.6), xlabel="fault level (in the spec's order)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(
        handles, labels, title="safety filter", loc="outside lower center", ncols=len(filters)
    )
    fig.suptitle(
        "fleet disconnections and collisions per fault level and safety filter\n"
        "(lines join consecutive levels of the same fault kinds)"
    )
    return fig


def fault_kinds(run: Run) -> list[frozenset[str]]:
    """The set of fault kinds of each of the run's fault levels, in the spec's order."""
    return [frozenset(f.kind for f in level.faults.faults) for level in run.spec.faults]


# --------------------------------------------------------------------------- tests


def level_comparisons(table: pd.DataFrame, baseline: str) -> pd.DataFrame:
    """Each fault level against ``baseline``, per setting, filter and rate of :data:`RATES`.

    The one-sided pooled two-sample z test (:func:`analysis.stats.proportion_test`) of
    H1: p_level > p_baseline, z = (p_l - p_b) / sqrt(p (1 - p) (1/n_l + 1/n_b)) with the
    pooled p = (k_l + k_b) / (n_l + n_b) and p-value ``p_higher`` = 1 - Phi(z) (NaN, with
    a ``note``, when both rates are 0 or 1, or a group has no run).

    Parameters
    ----------
    table : pandas.DataFrame
        Output of :func:`robustness_table`.
    baseline : str
        The level compared against (a key of the ``fault`` column).
    """
    if baseline not in set(table[FAULT_COLUMN]):
        raise AnalysisError(
            f"baseline fault level {baseline!r} is not in the run; its levels: "
            + ", ".join(dict.fromkeys(table[FAULT_COLUMN]))
        )
    base = table[table[FAULT_COLUMN] == baseline].set_index(["setting", "filter"])
    rows = []
    for row in table[table[FAULT_COLUMN] != baseline].itertuples(index=False):
        b, level = base.loc[(row.setting, row.filter)], getattr(row, FAULT_COLUMN)
        for col in RATES:
            k, kb = getattr(row, f"{col}s"), int(b[f"{col}s"])
            test = proportion_test(k, row.n, kb, int(b["n"]), lower_is_better=True)
            rows.append(
                {
                    "setting": row.setting, "filter": row.filter, FAULT_COLUMN: level,
                    "metric": col, "count": k, "n": row.n, "rate": test.value_a,
                    "lo": getattr(row, f"{col}_lo"), "hi": getattr(row, f"{col}_hi"),
                    "base_count": kb, "base_n": int(b["n"]), "base_rate": test.value_b,
                    "base_lo": b[f"{col}_lo"], "base_hi": b[f"{col}_hi"],
                    "z": test.statistic, "p_higher": test.p_b_better, "note": test.note,
                }
            )  # fmt: skip
    return pd.DataFrame(rows)


def _percent(rate: float, lo: float, hi: float) -> str:
    return f"{100 * rate:.1f} % [{100 * lo:.1f}, {100 * hi:.1f} %]"


def _p_text(p: float, note: str, alpha: float) -> str:
    if math.isnan(p):
        return f"no test: {note}"
    return f"p = {p:.2g}" + (f" < α = {alpha:g}" if p < alpha else "")


def level_sentence(rows: pd.DataFrame, baseline_text: str, alpha: float = 0.05) -> str:
    """One sentence on one (setting, filter, fault level) against the baseline, from its
    rows of :func:`level_comparisons` (one per rate, in :data:`RATES` order), e.g. "Under
    `gnss`, `lisic` disconnects in 12.0 % [5.4, 24.3 %] of 50 missions against 4.0 %
    [1.1, 13.5 %] without faults (p = 0.045 < α = 0.05), and collides in ..."; p is the
    one-sided p-value of a higher rate under the level (marked below ``alpha``), the
    brackets the Wilson intervals of :func:`robustness_table`."""
    first = rows.iloc[0]
    parts = []
    for i, row in enumerate(rows.itertuples(index=False)):
        verb = RATES[row.metric][0]
        of = f" of {row.n} missions" if i == 0 else ""
        against = f" {baseline_text}" if i == 0 else ""
        base_n = f" of {row.base_n}" if row.base_n != row.n else ""
        parts.append(
            f"{verb} in {_percent(row.rate, row.lo, row.hi)}{of} against "
            f"{_percent(row.base_rate, row.base_lo, row.base_hi)}{base_n}{against} "
            f"({_p_text(row.p_higher, row.note, alpha)})"
        )
    return f"Under `{first[FAULT_COLUMN]}`, `{first['filter']}` " + ", and ".join(parts) + "."


# --------------------------------------------------------------------------- report


def default_baseline(levels: Sequence[str]) -> str:
    """The level compared against by default: ``none`` if there is one, else the first."""
    return "none" if "none" in levels else levels[0]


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
    world = ", ".join(f"{k} = {v}" for k, v in spec.world.to_dict().items() if k != "name")
    filters = []
    for f in spec.filters:
        extra = {k: v for k, v in f.to_dict().items() if k not in ("name", "label")}
        text = f"`{f.key}`" + (f" = {f.name}" if f.key != f.name else "")
        filters.append(text + (" [" + ", ".join(f"{k} = {v}" for k, v in extra.items()) + "]"
                               if extra else ""))  # fmt: skip
    missions = f"{results['mission'].nunique()} (seed {spec.seed})"
    rows = [
        ("world", spec.world.name + (f" ({world})" if world else "")),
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
        "for every setting and filter.\n\n"
        + markdown_table(["level", "faults"], levels)
        + f"\nRuns: {len(results)} (mission x setting x fault level x filter), {failed} failed "
        "(counted in the table, left out of every statistic).\n"
    )  # fmt: skip


def robustness_markdown(table: pd.DataFrame) -> str:
    """:func:`robustness_table` as Markdown: counts with rates and Wilson intervals in percent,
    d_min(T) in km with its SEM, the reached fraction in percent; em dash where n = 0."""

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
    parts = [
        f"## Each fault level against `{baseline}`\n\n"
        f"p: one-sided pooled two-sample z test of a higher rate under the level than "
        f"{baseline_text} (`analysis.stats.proportion_test`); brackets: "
        f"{100 * (1 - alpha):g} % Wilson intervals; α = {alpha:g}, not corrected for the "
        f"{len(comparisons)} tests."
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

    Files: ``robustness.csv`` (:func:`robustness_table`), ``figures/robustness.<format>``
    (:func:`fig_robustness`, unless ``figures`` is False) and ``README.md``: the command
    that regenerates it (``command``, default :func:`regenerate_command`), the set-up with
    each fault level's parameters, the table, the figure, and per setting and filter one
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
    comparisons = level_comparisons(table, chosen)  # checks the baseline
    if isinstance(discussion, Path):
        try:
            discussion = discussion.read_text()
        except OSError as err:
            raise AnalysisError(f"--discussion: cannot read {discussion}: {err}") from err
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "robustness.csv", index=False)
    figure = "No figure (made with `--no-figures`).\n"
    if figures:
        fig = fig_robustness(results, levels=levels, kinds=fault_kinds(run), alpha=alpha)
        paths = [save_figure(fig, out / "figures" / f"robustness.{fmt}") for fmt in formats]
        rel = [Path(os.path.relpath(p, out)).as_posix() for p in paths]
        pngs = [r for r in rel if r.lower().endswith(".png")]
        caption = ("Disconnection and collision rates per fault level, filter and setting "
                   f"({100 * (1 - alpha):g} % Wilson intervals); lines join levels of the same "
                   "fault kinds.")  # fmt: skip
        figure = "".join(f"![{caption}]({p})\n\n" for p in pngs) + f"*{caption}*\n"
        others = [r for r in rel if r not in pngs]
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
