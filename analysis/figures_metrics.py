"""Figures of per-mission metrics over the missions.

Their distributions (paper Fig. 4) and the energy-decrease condition (paper Eq. 10).

:func:`fig_distributions` draws per filter and setting a box (quartiles, median, whiskers at
1.5 IQR) with every mission's value; :func:`fig_theory` the mean over the successful runs of
the fraction of vessel-steps meeting Eq. 10 and its implication (:data:`THEORY_COLUMNS`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from safeswarm.analysis.figures_base import (
    SETTING_COLORS,
    FigureSkipped,
    filters_and_settings,
    require_columns,
    slots,
)
from safeswarm.evaluation.metrics import METRICS

__all__ = ["THEORY_COLUMNS", "fig_distributions", "fig_theory", "percent_label"]

#: Results columns of the energy check (fractions of vessel-steps) and their axis labels
#: (the registry's symbols).
THEORY_COLUMNS: dict[str, str] = {
    c: METRICS[c].symbol for c in ("energy_holds_fraction", "energy_implication_ok_fraction")
}


def fig_distributions(
    results: pd.DataFrame, metrics: Sequence[str] = ("ipm", "lambda2_min")
) -> Figure:
    """Distributions of per-mission metrics per filter and setting (Fig. 4).

    One column per metric; per filter a box (quartiles, median, whiskers at 1.5 IQR) for each
    setting side by side, with every mission's value as a jittered point (scatter gid
    ``"<metric>|<filter>|<setting>"``), in the registry's display unit and axis label of
    the metric. NaN values are left out. A panel whose values are all >= 0 starts its y
    axis at 0 (points at 0 drawn whole); one whose values are all 0 spans 0..1 of the
    display unit and says "all values 0" (a text with gid ``"all-zero"``).
    """
    ok = require_columns(results, metrics, "distributions")
    filters, settings = filters_and_settings(ok)
    offsets, w = slots(len(filters), len(settings))
    jitter = np.random.default_rng(0)
    fig = Figure(figsize=(5.5 * len(metrics), 4.5), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(metrics)))
    for ax, metric in zip(axes, metrics, strict=True):
        info = METRICS.get(metric)
        shown = info.to_display if info else np.asarray
        label = info.axis_label() if info else metric
        drawn = []
        for j, setting in enumerate(settings):
            color = SETTING_COLORS[j % len(SETTING_COLORS)]
            for i, key in enumerate(filters):
                sel = (ok["filter"] == key) & (ok["setting"] == setting)
                values = shown(ok.loc[sel, metric].astype(float).dropna().to_numpy())
                if values.size == 0:
                    continue
                drawn.append(values)
                x = i + offsets[j]
                ax.boxplot(
                    values, positions=[x], widths=0.8 * w, patch_artist=True, showfliers=False,
                    boxprops={"facecolor": color, "alpha": 0.35}, medianprops={"color": "k"},
                )  # fmt: skip
                xs = x + jitter.uniform(-0.25 * w, 0.25 * w, values.size)
                ax.scatter(
                    xs, values, s=8, color=color, alpha=0.8, zorder=3,
                    gid=f"{metric}|{key}|{setting}", clip_on=False,
                )  # fmt: skip
        ax.set_xticks(np.arange(len(filters)), filters)
        ax.set(xlim=(-0.6, len(filters) - 0.4), xlabel="safety filter", ylabel=label)
        _value_axis(ax, np.concatenate(drawn) if drawn else np.empty(0))
        ax.grid(axis="y", alpha=0.3)
    handles = [
        Patch(color=SETTING_COLORS[j % len(SETTING_COLORS)], alpha=0.5, label=s.upper())
        for j, s in enumerate(settings)
    ]
    axes[0].legend(handles=handles, title="setting", fontsize=8)
    fig.suptitle(
        f"per-mission metrics over {ok['mission'].nunique()} missions, per safety filter "
        "and setting (boxes: quartiles, whiskers 1.5 IQR)"
    )
    return fig


def _value_axis(ax: Axes, values: np.ndarray) -> None:
    """Y limits of a panel of non-negative values: from 0 to 5 % above the largest.

    When every value is 0: 0..1 with the note "all values 0"; other panels keep theirs.
    """
    if values.size == 0 or values.min() < 0:
        return
    top = float(values.max())
    if top == 0.0:
        ax.set_ylim(0.0, 1.0)
        ax.text(
            0.5, 0.5, "all values 0", transform=ax.transAxes, ha="center", va="center",
            fontsize=10, color="0.25", gid="all-zero",
            bbox={"boxstyle": "round", "fc": "white", "ec": "0.6"},
        )  # fmt: skip
    else:
        ax.set_ylim(0.0, 1.05 * top)


def fig_theory(results: pd.DataFrame) -> Figure:
    """Mean fraction of vessel-steps meeting the energy conditions, per filter and setting.

    One panel per column of :data:`THEORY_COLUMNS` present in ``results``: bars of the mean
    over successful runs (NaN left out), settings side by side; each bar has the gid
    ``"<column>|<filter>|<setting>"``. :class:`FigureSkipped` if no column is present.
    """
    columns = [c for c in THEORY_COLUMNS if c in results]
    if not columns:
        raise FigureSkipped(f"theory: results have none of the columns {list(THEORY_COLUMNS)}")
    ok = require_columns(results, columns, "theory")
    filters, settings = filters_and_settings(ok)
    offsets, w = slots(len(filters), len(settings))
    holds = (
        ok.groupby(["filter", "setting"])["energy_holds_fraction"].mean()
        if "energy_holds_fraction" in ok
        else None
    )
    fig = Figure(figsize=(5.5 * len(columns), 4.5), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(columns)))
    vacuous_any = False
    for ax, col in zip(axes, columns, strict=True):
        means = ok.groupby(["filter", "setting"])[col].mean()
        for j, setting in enumerate(settings):
            for i, key in enumerate(filters):
                value = means.get((key, setting), np.nan)
                if not np.isfinite(value):
                    continue
                # the implication has no case where Eq. 10 never held: 100 % says nothing
                vacuous = (
                    col == "energy_implication_ok_fraction"
                    and holds is not None
                    and holds.get((key, setting), np.nan) == 0.0
                )
                vacuous_any |= vacuous
                bars = ax.bar(
                    i + offsets[j], value, width=w, color=SETTING_COLORS[j % len(SETTING_COLORS)],
                    gid=f"{col}|{key}|{setting}",
                    hatch="//" if vacuous else None, alpha=0.45 if vacuous else 1.0,
                )  # fmt: skip
                text = "vacuous" if vacuous else percent_label(value)
                ax.bar_label(bars, labels=[text], fontsize=7)
        ax.set_xticks(np.arange(len(filters)), filters)
        ax.set(ylim=(0, 1.15), ylabel=f"fraction of vessel-steps: {THEORY_COLUMNS[col]}")
        ax.grid(axis="y", alpha=0.3)
        handles = [Patch(color=SETTING_COLORS[j % len(SETTING_COLORS)], label=st.upper())
                   for j, st in enumerate(settings)]  # fmt: skip
        ax.legend(handles=handles, fontsize=8, title="setting")
    n = ok["mission"].nunique()
    title = f"energy-decrease condition (paper Eq. 10), means over {n} missions"
    if vacuous_any:
        title += "\nhatched: vacuous (Eq. 10 never held, so the implication had no case)"
    fig.suptitle(title)
    return fig


def percent_label(value: float) -> str:
    """A fraction as a bar label in percent that hides no small value.

    "0 %" only for 0, "< 0.1 %" below a thousandth, else three significant digits ("0.42 %", "53.2
    %").
    """
    if value == 0.0:
        return "0 %"
    if 0.0 < value < 1e-3:
        return "< 0.1 %"
    return f"{100.0 * value:.3g} %"
