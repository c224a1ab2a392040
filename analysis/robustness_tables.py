"""The numbers of the robustness report of a fault study (:mod:`safeswarm.analysis.robustness`).

Functions of the results table of a run with fault levels (the level's key in the ``fault``
column): :func:`robustness_table` (rates and means per setting, fault level and filter, with
Wilson intervals), :func:`fig_robustness` (rates against the fault level) and
:func:`level_comparisons` (each level against the baseline level: the one-sided pooled
two-sample z test of a higher rate under the level, z = (p_l - p_b) / sqrt(p (1 - p)
(1/n_l + 1/n_b)) with p = (k_l + k_b) / (n_l + n_b), p-value 1 - Phi(z)).
Reading the run and writing the report are :mod:`safeswarm.analysis.robustness`.

One figure per study, not one per fault kind: a level may combine kinds (noise with
failures), so the levels are a categorical axis in the order the spec lists them. Lines
join consecutive levels only where they are of the same kinds (the baseline without faults
joins the next level of any kind), so that a line reads as a trend in one kind's severity
when the spec orders that kind's levels by it.

Rates (disconnection, collision) are fractions k / n of the n successful runs of a group
(non-empty ``error``: left out of every statistic), with the Wilson score interval
(:func:`safeswarm.analysis.stats.wilson_interval`); d_min(T) is the mean in km with its standard
error (:func:`safeswarm.analysis.figures_tradeoff.dmin_km_mean_sem`, as in the trade-off figure).
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Sequence

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from safeswarm.analysis.figures_base import CATEGORICAL, ok_runs
from safeswarm.analysis.figures_tradeoff import dmin_km_mean_sem
from safeswarm.analysis.stats import AnalysisError, proportion_test, wilson_interval
from safeswarm.evaluation.metrics import METRICS
from safeswarm.experiment.rundir.results import FAULT_COLUMN
from safeswarm.experiment.spec import SETTINGS

__all__ = ["RATES", "fig_robustness", "level_comparisons", "robustness_table"]

#: The rates of the report: results column -> (verb of the sentences, panel row label).
RATES: dict[str, tuple[str, str]] = {
    c: (verb, f"{METRICS[c].axis_label(summary=True)} [fraction of missions]")
    for c, verb in (("disconnection", "disconnects"), ("collision", "collides"))
}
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
    ok = ok_runs(results)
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


# --------------------------------------------------------------------------- figure


def _joined(kinds: Sequence[frozenset[str]] | None, n: int) -> list[bool]:
    """Whether level i is joined to level i + 1.

    Joined: same kinds, or i without faults (all joined for ``kinds`` None).
    """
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
    """A level key broken after '_' or '+' into lines of at most ``width`` characters.

    A longer piece stays whole; joining the lines gives the key back.
    """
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
    same ``kinds`` (per level, its set of fault kinds, e.g.
    :func:`safeswarm.analysis.robustness.fault_kinds`; the empty set, no faults, joins the next
    level; None: every level joined). Filters are dodged by a few hundredths along x so that equal
    rates stay apart. y from 0, shared along a row.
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
                color, xi = CATEGORICAL[i % len(CATEGORICAL)], x + dodge[i]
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


# --------------------------------------------------------------------------- tests


def level_comparisons(table: pd.DataFrame, baseline: str) -> pd.DataFrame:
    """Each fault level against ``baseline``, per setting, filter and rate of :data:`RATES`.

    The one-sided pooled two-sample z test (:func:`safeswarm.analysis.stats.proportion_test`) of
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
