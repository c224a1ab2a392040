"""The numbers of the robustness report of a fault study (:mod:`safeswarm.analysis.robustness`).

Functions of the results table of a run with fault levels (the level's key in the ``fault``
column): :func:`robustness_table` (rates and means per setting, fault level and filter, with
Wilson intervals), :func:`fig_robustness` (rates against the fault level) and
:func:`level_comparisons` (each level against the baseline level, paired by mission: the
exact McNemar test of a higher rate under the level and the Newcombe interval of the paired
difference, Holm over all of them; no test where the filter does not see the fault).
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
from statsmodels.stats.multitest import multipletests

from safeswarm.analysis.figures_base import CATEGORICAL, ok_runs
from safeswarm.analysis.figures_tradeoff import dmin_km_mean_sem
from safeswarm.analysis.paired import mcnemar_superiority, newcombe_interval
from safeswarm.analysis.stats import AnalysisError, wilson_interval
from safeswarm.evaluation.metrics import METRICS
from safeswarm.experiment.rundir.results import FAULT_COLUMN
from safeswarm.experiment.spec import SETTINGS

__all__ = ["NOT_SEEN", "RATES", "fig_robustness", "level_comparisons", "robustness_table"]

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


#: The columns of a run's rows that a fault can change; a level whose rows equal the baseline
#: level's in all of them, mission by mission, is one the filter does not see.
_OUTCOMES = (
    "disconnection",
    "collision",
    "min_pair_distance",
    "lambda2_min",
    "ipm",
    "dmin_target",
    "reached_fraction",
)
#: The note of a comparison without a test because the filter's rows do not change.
NOT_SEEN = "not seen by this filter: its rows equal those of the baseline level on every mission"


def _paired(results: pd.DataFrame, setting: str, key: str, level: str, baseline: str
            ) -> pd.DataFrame:  # fmt: skip
    """The rows of (setting, filter) under ``level`` and ``baseline``, one line a mission.

    Columns ``(<column>, "level")`` and ``(<column>, "base")``; missions where either run
    failed are left out.
    """
    ok = ok_runs(results)
    mine = ok[(ok["setting"] == setting) & (ok["filter"] == key)]
    columns = [c for c in _OUTCOMES if c in mine]
    both = [
        mine[mine[FAULT_COLUMN] == lv].set_index("mission")[columns] for lv in (level, baseline)
    ]
    return pd.concat(both, axis=1, keys=["level", "base"], join="inner").swaplevel(axis=1)


def _identical(pairs: pd.DataFrame) -> bool:
    """Whether every outcome column is equal (NaN equal to NaN) on every mission."""
    for column in dict.fromkeys(pairs.columns.get_level_values(0)):
        a, b = pairs[(column, "level")], pairs[(column, "base")]
        if not ((a == b) | (a.isna() & b.isna())).all():
            return False
    return True


def level_comparisons(
    results: pd.DataFrame,
    baseline: str,
    alpha: float = 0.05,
    *,
    levels: Sequence[str] | None = None,
) -> pd.DataFrame:
    """Each fault level against ``baseline``, paired by mission, per setting, filter and rate.

    A filter flies the same missions under every level, so its rows pair by mission (missions
    where either run failed are left out; ``n`` pairs). For each rate of :data:`RATES`, with b
    the missions where only the level has the event and c those where only the baseline has
    it: the paired difference D = (b - c) / n with its two-sided Newcombe interval at
    1 - ``alpha`` (``diff_lo``, ``diff_hi``; :func:`safeswarm.analysis.paired.newcombe_interval`)
    and the one-sided exact McNemar p-value of a higher rate under the level, P(X >= b) for
    X ~ Bin(b + c, 1/2) (``p_higher``). The tested rows are one family: ``p_holm`` is Holm's
    adjustment over all of them (:func:`statsmodels.stats.multitest.multipletests`) and
    ``higher`` says whether it falls below ``alpha``. A level whose rows equal the baseline's
    in every outcome on every mission is not seen by the filter (a filter that reads no other
    vessel's position under dropped links or stale positions): no test, ``note`` says so.
    ``rate``/``base_rate`` are the marginal rates over the pairs, with their Wilson intervals.

    Raises
    ------
    AnalysisError
        No ``fault`` column, ``baseline`` not a level of the results, or a missing column.
    """
    order = _levels(results, levels)
    if baseline not in order:
        raise AnalysisError(
            f"baseline fault level {baseline!r} is not in the run; its levels: " + ", ".join(order)
        )
    missing = [c for c in ("setting", "filter", "mission", *RATES) if c not in results]
    if missing:
        raise AnalysisError(f"robustness: the results have no column(s) {missing}")
    present = set(results["setting"])
    settings = [s for s in SETTINGS if s in present] + sorted(present - set(SETTINGS))
    filters = list(dict.fromkeys(results["filter"].astype(str)))
    rows = []
    for setting, key, level in itertools.product(settings, filters, order):
        if level == baseline:
            continue
        pairs = _paired(results, setting, key, level, baseline)
        unseen = len(pairs) > 0 and _identical(pairs)
        for col in RATES:
            a = pairs[(col, "level")].astype(bool).to_numpy()
            b = pairs[(col, "base")].astype(bool).to_numpy()
            n, k, kb = a.size, int(a.sum()), int(b.sum())
            only_level, only_base = int(np.sum(a & ~b)), int(np.sum(~a & b))
            row = {"setting": setting, "filter": key, FAULT_COLUMN: level, "metric": col,
                   "n": n, "count": k, "base_count": kb, "discordant_level": only_level,
                   "discordant_base": only_base}  # fmt: skip
            row |= dict(zip(("rate", "lo", "hi"), _wilson(k, n, alpha), strict=True))
            row |= dict(
                zip(("base_rate", "base_lo", "base_hi"), _wilson(kb, n, alpha), strict=True)
            )
            row["difference"] = (only_level - only_base) / n if n else math.nan
            row["diff_lo"], row["diff_hi"] = (
                newcombe_interval(int(np.sum(a & b)), only_level, only_base,
                                  int(np.sum(~a & ~b)), alpha) if n else (math.nan,) * 2
            )  # fmt: skip
            note = NOT_SEEN if unseen else ("no missions" if n == 0 else "")
            row["p_higher"] = mcnemar_superiority(only_base, only_level) if not note else math.nan
            row["note"] = note
            rows.append(row)
    table = pd.DataFrame(rows)
    table["p_holm"], table["higher"] = math.nan, False
    tested = table["p_higher"].notna() if len(table) else pd.Series(dtype=bool)
    if tested.any():
        reject, adjusted, _, _ = multipletests(table.loc[tested, "p_higher"], alpha, method="holm")
        table.loc[tested, "p_holm"], table.loc[tested, "higher"] = adjusted, reject
    return table


def _wilson(k: int, n: int, alpha: float) -> tuple[float, float, float]:
    """(k / n, Wilson interval) at 1 - alpha; NaN for n = 0."""
    if n == 0:
        return (math.nan,) * 3
    lo, hi = wilson_interval(k, n, alpha)
    return k / n, lo, hi
