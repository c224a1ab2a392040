"""The trade-off figure of a study: disconnection rate against mean distance to the target.

:func:`tradeoff_table` gives per setting and filter, over n successful runs with k
disconnections, the rate k / n with its Wilson score interval at level 1 - alpha,

    (p + z^2/(2n) -+ z sqrt(p (1 - p)/n + z^2/(4n^2))) / (1 + z^2/n),   z = Phi^-1(1 - alpha/2),

and the mean of the m finite d_min(T) values in km with its standard error s / sqrt(m)
(:func:`dmin_km_mean_sem`, s with ddof 1). :func:`fig_tradeoff` draws them, with the points
of a parameter sweep if given; points that would hide one another are set side by side, on
the drawing only.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.transforms import offset_copy

from safeswarm.analysis.figures_base import (
    CATEGORICAL,
    FigureSkipped,
    filters_and_settings,
    ok_runs,
    require_columns,
)
from safeswarm.analysis.stats import wilson_interval
from safeswarm.evaluation.metrics import METRICS
from safeswarm.viz import add_point_key, coinciding_labels, label_points, point_groups

__all__ = [
    "COINCIDE",
    "DODGE_PT",
    "FILTER_MARKERS",
    "dmin_km_mean_sem",
    "fig_tradeoff",
    "tradeoff_table",
]

#: The two metrics of the trade-off figure.
_DISC, _DMIN = METRICS["disconnection"], METRICS["dmin_target"]
#: Axis label of a rate (a fraction of missions) of the trade-off figure.
_DISC_LABEL = f"{_DISC.axis_label(summary=True)} [fraction of missions]"
#: Marker shape of each filter (in order of first appearance), as its colour is.
FILTER_MARKERS = ("o", "s", "^", "D", "v", "P", "X")
#: Fill of each setting's markers: the first filled, the second open (white), then half.
_SETTING_FILLS = ("full", "open", "left", "bottom")
#: Marker size [pt] of a filter's point, and the sideways step [pt] between coinciding points.
_MS, DODGE_PT = 8.0, 10.0
#: Points closer than this along each axis, in fractions of the axes, coincide (and are dodged):
#: about one marker (8 pt) at the figure's size, so that one marker would hide most of another.
COINCIDE = 0.025


def _fill(j: int, color: str) -> dict[str, Any]:
    """Marker face of setting ``j``: filled, open (white), or half filled (left, bottom)."""
    fill = _SETTING_FILLS[j % len(_SETTING_FILLS)]
    if fill == "full":
        return {"mfc": color}
    if fill == "open":
        return {"mfc": "white"}
    return {"mfc": color, "fillstyle": fill, "markerfacecoloralt": "white"}


def tradeoff_table(results: pd.DataFrame, alpha: float = 0.05) -> pd.DataFrame:
    """Disconnection rate and distance to target per setting and filter.

    Per group of n successful runs with k disconnections: ``rate`` = k / n with the Wilson
    score interval [``rate_lo``, ``rate_hi``] at level 1 - ``alpha``; ``dmin_km_mean`` and
    ``dmin_km_sem`` = s / sqrt(m) (s the sample standard deviation, ddof 1, of the m finite
    d_min(T) values in the registry's display unit, km; 0 for m = 1).
    """
    ok = ok_runs(results)
    filters, settings = filters_and_settings(ok)
    rows = []
    for setting in settings:
        for key in filters:
            g = ok[(ok["setting"] == setting) & (ok["filter"] == key)]
            disc = g["disconnection"].dropna().astype(bool)
            n, k = len(disc), int(disc.sum())
            mean, sem, m = dmin_km_mean_sem(g)
            if n == 0 or m == 0:
                continue
            lo, hi = wilson_interval(k, n, alpha)
            rows.append(
                {
                    "setting": setting, "filter": key, "n": n, "disconnections": k,
                    "rate": k / n, "rate_lo": lo, "rate_hi": hi,
                    "dmin_km_mean": mean, "dmin_km_sem": sem,
                }
            )  # fmt: skip
    return pd.DataFrame(rows)


def dmin_km_mean_sem(rows: pd.DataFrame) -> tuple[float, float, int]:
    """Mean, standard error and count m of the finite d_min(T) values of ``rows``, in km.

    The standard error is s / sqrt(m) (s the sample standard deviation, ddof 1; 0 for m = 1); (NaN,
    NaN, 0) without values.
    """
    dmin = _DMIN.to_display(rows[_DMIN.column].astype(float).dropna().to_numpy())
    if dmin.size == 0:
        return np.nan, np.nan, 0
    sem = float(np.std(dmin, ddof=1) / np.sqrt(dmin.size)) if dmin.size > 1 else 0.0
    return float(dmin.mean()), sem, int(dmin.size)


def fig_tradeoff(results: pd.DataFrame, sweep: pd.DataFrame | None = None) -> Figure:
    """Disconnection rate vs mean d_min(T) [km] per filter (colour and shape) and setting (fill).

    Vertical bars: 95 % Wilson intervals of the rate; horizontal bars: the SEM of d_min(T)
    (see :func:`tradeoff_table`). Each point is an errorbar container labelled
    ``"<filter> (<setting>)"``, its marker the filter's :data:`FILTER_MARKERS` shape in the
    filter's colour, filled for the first setting and open for the second. Points that would
    hide one another (closer than :data:`COINCIDE` of the axes along both axes, e.g. several
    filters at d_min = 0 with equal rates) are drawn side by side, :data:`DODGE_PT` apart to
    the right of the first, bars and all, and a note under the axes (gid ``"dodge-note"``)
    names them: the offset is in the drawing's transform only, so the artists' data and every
    reported number are the table's values. ``sweep`` adds black points (columns ``label``,
    ``disconnection_rate``, ``dmin_target_km_mean``, optionally ``setting``: then filled for
    the first setting and open for the others), e.g. from a parameter sweep: scatters with gid
    ``"sweep"``, numbered 1, 2, ... by distinct ``label`` (coinciding points share one label,
    :func:`~safeswarm.viz.label_points`) with a key right of the axes.
    """
    require_columns(results, ("disconnection", "dmin_target"), "tradeoff")
    table = tradeoff_table(results)
    if table.empty:
        raise FigureSkipped("tradeoff: no group with both disconnection and d_min(T) values")
    filters, settings = list(dict.fromkeys(table["filter"])), list(dict.fromkeys(table["setting"]))
    fig = Figure(figsize=(8.5 if sweep is not None else 7, 5), layout="constrained")
    ax = fig.subplots()
    points = []
    for row in table.itertuples():
        i, j = filters.index(row.filter), settings.index(row.setting)
        color = CATEGORICAL[i % len(CATEGORICAL)]
        points.append(ax.errorbar(
            row.dmin_km_mean, row.rate, xerr=row.dmin_km_sem,
            yerr=[[row.rate - row.rate_lo], [row.rate_hi - row.rate]],
            color=color, marker=FILTER_MARKERS[i % len(FILTER_MARKERS)], ms=_MS, capsize=3,
            lw=1.2, ls="none", label=f"{row.filter} ({row.setting})", mew=1.5, clip_on=False,
            **_fill(j, color),
        ))  # fmt: skip
    if sweep is not None:
        x, y = _DMIN.summary_column, _DISC.summary_column
        missing = {"label", x, y} - set(sweep)
        if missing:
            raise ValueError(f"fig_tradeoff: sweep lacks columns {sorted(missing)}")
        if "setting" in sweep:
            settings += [s for s in dict.fromkeys(sweep["setting"]) if s not in settings]
        blocks = sweep.groupby("setting", sort=False) if "setting" in sweep else [(None, sweep)]
        for setting, block in blocks:
            j = settings.index(setting) if setting is not None else -1
            style: dict[str, Any] = (
                {"marker": "x", "color": "k"} if j < 0
                else {"marker": "o", "edgecolors": "k", "facecolors": "k" if j == 0 else "white"}
            )  # fmt: skip
            ax.scatter(block[x], block[y], s=24, lw=1.0, zorder=4, gid="sweep", clip_on=False,
                       **style)  # fmt: skip
    ax.set(
        ylim=(0.0, 1.02),
        xlim=(0.0, None),
        xlabel=f"{_DMIN.axis_label(summary=True)}  (± SEM)",
        ylabel=f"{_DISC_LABEL}  (95 % Wilson)",
        title=f"connectivity vs progress to target ({table['n'].max()} missions per point)",
    )
    ax.grid(alpha=0.3)
    _dodge(fig, ax, table, points)
    # two legends of markers alone (no error bars through them): colour and shape = filter,
    # fill = setting (filled for the first, open for the second)
    marks = [Line2D([], [], color=CATEGORICAL[i % len(CATEGORICAL)], ls="none", ms=_MS,
                    marker=FILTER_MARKERS[i % len(FILTER_MARKERS)], mew=1.5, label=key)
             for i, key in enumerate(filters)]  # fmt: skip
    if sweep is not None:
        marks.append(Line2D([], [], color="k", marker="o", ms=5, ls="none", label="sweep"))
    fills = [Line2D([], [], color="0.3", marker="o", ls="none", ms=_MS, mew=1.5,
                    label=setting.upper(), **_fill(j, "0.3"))
             for j, setting in enumerate(settings)]  # fmt: skip
    first = ax.legend(handles=marks, title="filter", fontsize=8, loc="upper right")
    ax.add_artist(first)
    ax.legend(handles=fills, title="setting", fontsize=8, loc="center right")
    if sweep is not None:
        runs = ""
        if "n_runs" in sweep:
            lo, hi = int(sweep["n_runs"].min()), int(sweep["n_runs"].max())
            runs = f" ({hi} missions each)" if lo == hi else f" ({lo}-{hi} missions each)"
        _number_sweep(
            ax, sweep[x].to_numpy(float), sweep[y].to_numpy(float), sweep["label"],
            f"sweep points{runs}",
        )  # fmt: skip
    return fig


def _dodge(fig: Figure, ax: Axes, table: pd.DataFrame, points: Sequence[Any]) -> None:
    """Draw coinciding points of ``table`` side by side, and say so under the axes.

    ``points`` are the rows' errorbar containers. Rows whose points coincide within
    :data:`COINCIDE` of the axes along both axes (:func:`~safeswarm.viz.point_groups` on the
    final limits) are set :data:`DODGE_PT` apart to the right, in table order: the k-th of a
    group (from 0) has marker and bars drawn in the data transform offset by k x DODGE_PT
    points, so that its data (and every reported number) stay the table's values. The note
    (gid ``"dodge-note"``) names each group, left to right.
    """
    x, y = table["dmin_km_mean"].to_numpy(float), table["rate"].to_numpy(float)
    groups = [g for g in point_groups(x, y, ax.get_xlim(), ax.get_ylim(), COINCIDE) if len(g) > 1]
    for group in groups:
        for k, i in enumerate(group[1:], start=1):
            shifted = offset_copy(ax.transData, fig=fig, x=k * DODGE_PT, y=0.0, units="points")
            for artist in points[i].get_children():
                artist.set_transform(shifted)
    if groups:
        named = "; ".join(
            ", ".join(f"{table['filter'].iat[i]} ({table['setting'].iat[i].upper()})" for i in g)
            for g in groups
        )
        note = (f"Coinciding points drawn side by side, {DODGE_PT:g} pt apart, left to right "
                f"(drawing only; the values are the tables'): {named}")  # fmt: skip
        fig.supxlabel(
            textwrap.fill(note, 130, break_on_hyphens=False), fontsize=7, color="0.3"
        ).set_gid("dodge-note")


def _number_sweep(
    ax: Axes, x: np.ndarray, y: np.ndarray, labels: Sequence[str], title: str
) -> None:
    """Number the sweep points by distinct label (1, 2, ... in order of appearance).

    The key (``title``) goes right of the axes, with one label per group of coinciding points.
    """
    names = list(dict.fromkeys(labels))
    numbers = [names.index(label) + 1 for label in labels]
    together = coinciding_labels(x, y, numbers, ax.get_xlim(), ax.get_ylim())
    add_point_key(ax, names, title, coinciding=together)
    label_points(ax, x, y, numbers)
