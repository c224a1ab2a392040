"""Figures of a study, from its results table, missions and trajectories.

One function per figure, each returning a matplotlib :class:`~matplotlib.figure.Figure`
built with the object-oriented API (no pyplot, no global state):

=====================  =========================================================
``fig_potential``      the pair potential psi(d) for several kappa (paper Fig. 2)
``fig_missions``       the missions on a map (paper Fig. 3)
``fig_distributions``  IPM and lambda2_min per filter and setting (paper Fig. 4)
``fig_tradeoff``       disconnection rate vs mean d_min(T), with intervals
``fig_theory``         fraction of vessel-steps meeting Eq. 10 (and its implication)
``fig_mission_example``  one mission, several filters side by side (paper Fig. 5)
``fig_energy``         H(t) of one trajectory and the Eq. 10 check over time
=====================  =========================================================

:func:`make_figures` writes all of them from a run directory. A figure that cannot be
drawn from what the run holds raises :class:`FigureSkipped`; ``make_figures`` prints its
reason and goes on with the others. Rows whose ``error`` is not empty (failed runs) are
left out of every statistic.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch

from analysis.stats import wilson_interval
from safeswarm.config import SwarmParams
from safeswarm.errors import SafeswarmError
from safeswarm.experiment import Run, build_world, replay
from safeswarm.experiment.spec import SETTINGS
from safeswarm.metrics import METRICS, evaluate
from safeswarm.missions import Mission
from safeswarm.ocean.base import CurrentField
from safeswarm.plotting import (
    LINK_COLOR,
    LINK_WIDTH,
    OKABE_ITO,
    START_COLOR,
    TARGET_COLOR,
    add_point_key,
    add_trajectory_colorbars,
    coinciding_labels,
    draw_trajectories,
    label_points,
    mission_legend_handles,
    plot_missions,
    save_figure,
    trajectory_extent,
    trajectory_legend_handles,
)
from safeswarm.potential import DEFAULT_LENGTH_SCALE, PairPotential
from safeswarm.theory import energy_check, plot_energy
from safeswarm.trajectory import trajectory_mission, trajectory_params

__all__ = [
    "FIGURES",
    "THEORY_COLUMNS",
    "FigureSkipped",
    "choose_example_mission",
    "dmin_km_mean_sem",
    "example_note",
    "fig_distributions",
    "fig_energy",
    "fig_mission_example",
    "fig_missions",
    "fig_potential",
    "fig_theory",
    "fig_tradeoff",
    "make_figures",
    "ok_rows",
    "tradeoff_table",
]

#: Figure names written by :func:`make_figures`, in order.
FIGURES: tuple[str, ...] = (
    "potential",
    "missions",
    "distributions",
    "tradeoff",
    "theory",
    "example",
    "energy",
)
#: Results columns of the energy check (fractions of vessel-steps) and their axis labels
#: (the registry's symbols).
THEORY_COLUMNS: dict[str, str] = {
    c: METRICS[c].symbol for c in ("energy_holds_fraction", "energy_implication_ok_fraction")
}
#: The two metrics of the trade-off figure.
_DISC, _DMIN = METRICS["disconnection"], METRICS["dmin_target"]
#: Colour-blind-safe categorical colours (Okabe-Ito): settings, filters, kappas.
_SETTING_COLORS = OKABE_ITO[:4]
_CATEGORICAL = OKABE_ITO[:7]  # filters, kappas; black is kept for sweep points
_MARKERS = ("o", "s", "^", "D")
#: Axis label of a rate (a fraction of missions) of the trade-off figure.
_DISC_LABEL = f"{_DISC.axis_label(summary=True)} [fraction of missions]"


class FigureSkipped(SafeswarmError):
    """A figure cannot be drawn from what the run holds; the message says why."""


# --------------------------------------------------------------------------- results


def ok_rows(results: pd.DataFrame) -> pd.DataFrame:
    """The rows of successful runs (``error`` empty or missing)."""
    if "error" not in results:
        return results
    return results[results["error"].fillna("") == ""]


def _order(results: pd.DataFrame) -> tuple[list[str], list[str]]:
    """Filters in order of first appearance; settings in :data:`SETTINGS` order."""
    filters = list(dict.fromkeys(results["filter"]))
    present = set(results["setting"])
    settings = [s for s in SETTINGS if s in present] + sorted(present - set(SETTINGS))
    return filters, settings


def _slots(n_filters: int, n_settings: int, width: float = 0.8) -> tuple[np.ndarray, float]:
    """Offsets (n_settings,) of the settings around each filter's tick, and one slot width."""
    w = width / n_settings
    return (np.arange(n_settings) - (n_settings - 1) / 2) * w, w


def _require(results: pd.DataFrame, columns: Sequence[str], figure: str) -> pd.DataFrame:
    missing = [c for c in ("setting", "filter", *columns) if c not in results]
    if missing:
        raise FigureSkipped(f"{figure}: results have no column(s) {missing}")
    ok = ok_rows(results)
    if ok.empty:
        raise FigureSkipped(f"{figure}: no successful runs in the results")
    return ok


# --------------------------------------------------------------------------- Fig. 2


def fig_potential(
    params: SwarmParams,
    kappas: Sequence[float] = (1, 2, 4),
    *,
    length_scale: float = DEFAULT_LENGTH_SCALE,
    n: int = 400,
) -> Figure:
    """The pair potential psi(d) of :mod:`safeswarm.potential` for several kappa (Fig. 2).

    Connected branch psi(d) = kappa R / (d (R - d)) (units of L = ``length_scale``) on
    ``n`` points of [R_coll, R_com) plus d = R_com / 2, where it is minimal (psi' = 0 at
    2 d = R); the disconnected branch sqrt(d - R + eps) on [R_com - eps, 1.1 R_com]
    (independent of kappa). Lines carry gids ``"connected-kappa-<k>"`` and
    ``"disconnected"``; x data is d [km].
    """
    r, r_coll, eps = params.r_com, params.r_coll, params.epsilon
    d = np.union1d(np.linspace(r_coll, r, n, endpoint=False), [r / 2])
    fig = Figure(figsize=(7, 4.5), layout="constrained")
    ax = fig.subplots()
    minima = []
    for i, k in enumerate(kappas):
        psi = PairPotential(replace(params, kappa=float(k)), length_scale).value(d, True)
        minima.append(psi.min())
        ax.plot(
            d / 1e3, psi, lw=1.5, color=_CATEGORICAL[i % len(_CATEGORICAL)],
            label=f"connected, κ = {k:g}", gid=f"connected-kappa-{k:g}",
        )  # fmt: skip
    d_off = np.linspace(r - eps, 1.1 * r, 200)
    ax.plot(
        d_off / 1e3,
        PairPotential(params, length_scale).value(d_off, False),
        color="0.3",
        ls="--",
        lw=1.2,
        label="disconnected",
        gid="disconnected",
    )
    ax.axvline(r / 2e3, color="k", ls=":", lw=1.0, label="R_com / 2")
    ax.axvline(r / 1e3, color=TARGET_COLOR, ls="-", lw=0.8, label="R_com")
    ax.axvspan((r - eps) / 1e3, r / 1e3, color=TARGET_COLOR, alpha=0.15, lw=0, label="hysteresis ε")
    ax.set(
        xlim=(0, 1.1 * r / 1e3),
        ylim=(0, 6 * max(minima)),
        xlabel="pair distance d [km]",
        ylabel=f"ψ(d) [-]  (L = {length_scale / 1e3:g} km)",
        title=f"pair potential: R_coll = {r_coll:g} m, R_com = {r / 1e3:g} km, ε = {eps:g} m",
    )
    ax.legend(fontsize=8, loc="upper center")
    return fig


# --------------------------------------------------------------------------- Fig. 3


def fig_missions(missions: Sequence[Mission]) -> Figure:
    """The missions on a map (Fig. 3).

    Geographic missions (all with a frame): :func:`safeswarm.plotting.plot_missions`, an
    equirectangular lon/lat map with land and coastline. Metric missions (no frame): fleet
    starts (dots) and target disks (circles) in km of the world's frame, a thin line (gid
    ``"fleet-target-link"``) from each fleet's centroid to its target, the legend of
    :func:`~safeswarm.plotting.mission_legend_handles`. Mixed lists raise
    :class:`FigureSkipped`.
    """
    if not missions:
        raise FigureSkipped("missions: no missions")
    framed = [m.frame is not None for m in missions]
    if all(framed):
        return plot_missions(list(missions))
    if any(framed):
        raise FigureSkipped("missions: some missions have a geographic frame and some do not")
    fig = Figure(figsize=(7, 6.5), layout="constrained")
    ax = fig.subplots()
    for i, m in enumerate(missions):
        starts, target = m.starts / 1e3, np.array(m.target) / 1e3
        centre = starts.mean(axis=0)
        ax.scatter(starts[:, 0], starts[:, 1], s=4, color=START_COLOR, lw=0)
        ax.plot(*np.column_stack([centre, target]), color=LINK_COLOR, lw=LINK_WIDTH,
                gid="fleet-target-link")  # fmt: skip
        ax.add_patch(Circle(target, m.target_radius / 1e3, fill=False, color=TARGET_COLOR, lw=1.0))
        if len(missions) <= 40:
            ax.annotate(str(i), centre, fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.autoscale_view()
    ax.set(
        xlabel="x [km]",
        ylabel="y [km]",
        aspect="equal",
        title=f"{len(missions)} missions in the world's metric frame (x east, y north)",
    )
    ax.legend(handles=mission_legend_handles(), loc="best", fontsize=8)
    return fig


# --------------------------------------------------------------------------- Fig. 4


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
    ok = _require(results, metrics, "distributions")
    filters, settings = _order(ok)
    offsets, w = _slots(len(filters), len(settings))
    jitter = np.random.default_rng(0)
    fig = Figure(figsize=(5.5 * len(metrics), 4.5), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(metrics)))
    for ax, metric in zip(axes, metrics, strict=True):
        info = METRICS.get(metric)
        shown = info.to_display if info else np.asarray
        label = info.axis_label() if info else metric
        drawn = []
        for j, setting in enumerate(settings):
            color = _SETTING_COLORS[j % len(_SETTING_COLORS)]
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
        Patch(color=_SETTING_COLORS[j % len(_SETTING_COLORS)], alpha=0.5, label=s.upper())
        for j, s in enumerate(settings)
    ]
    axes[0].legend(handles=handles, title="setting", fontsize=8)
    fig.suptitle(
        f"per-mission metrics over {ok['mission'].nunique()} missions, per safety filter "
        "and setting (boxes: quartiles, whiskers 1.5 IQR)"
    )
    return fig


def _value_axis(ax: Axes, values: np.ndarray) -> None:
    """y limits of a panel of non-negative values: from 0 to 5 % above the largest, or
    0..1 with the note "all values 0" when every value is 0; other panels keep theirs."""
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


# --------------------------------------------------------------------------- trade-off


def tradeoff_table(results: pd.DataFrame, alpha: float = 0.05) -> pd.DataFrame:
    """Disconnection rate and distance to target per setting and filter.

    Per group of n successful runs with k disconnections: ``rate`` = k / n with the Wilson
    score interval [``rate_lo``, ``rate_hi``] at level 1 - ``alpha``; ``dmin_km_mean`` and
    ``dmin_km_sem`` = s / sqrt(m) (s the sample standard deviation, ddof 1, of the m finite
    d_min(T) values in the registry's display unit, km; 0 for m = 1).
    """
    ok = ok_rows(results)
    filters, settings = _order(ok)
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
    """Mean of the m finite d_min(T) values of ``rows`` in km, its standard error
    s / sqrt(m) (s the sample standard deviation, ddof 1; 0 for m = 1), and m
    (NaN, NaN, 0 without values)."""
    dmin = _DMIN.to_display(rows[_DMIN.column].astype(float).dropna().to_numpy())
    if dmin.size == 0:
        return np.nan, np.nan, 0
    sem = float(np.std(dmin, ddof=1) / np.sqrt(dmin.size)) if dmin.size > 1 else 0.0
    return float(dmin.mean()), sem, int(dmin.size)


def fig_tradeoff(results: pd.DataFrame, sweep: pd.DataFrame | None = None) -> Figure:
    """Disconnection rate vs mean d_min(T) [km] per filter (colour) and setting (marker).

    Vertical bars: 95 % Wilson intervals of the rate; horizontal bars: the SEM of d_min(T)
    (see :func:`tradeoff_table`). Each point is an errorbar container labelled
    ``"<filter> (<setting>)"``. ``sweep`` adds black points (columns ``label``,
    ``disconnection_rate``, ``dmin_target_km_mean``, optionally ``setting``: then drawn
    with that setting's marker), e.g. from a parameter sweep: scatters with gid
    ``"sweep"``, numbered 1, 2, ... by distinct ``label`` (coinciding points share one
    label, :func:`~safeswarm.plotting.label_points`) with a key right of the axes.
    """
    _require(results, ("disconnection", "dmin_target"), "tradeoff")
    table = tradeoff_table(results)
    if table.empty:
        raise FigureSkipped("tradeoff: no group with both disconnection and d_min(T) values")
    filters, settings = list(dict.fromkeys(table["filter"])), list(dict.fromkeys(table["setting"]))
    fig = Figure(figsize=(8.5 if sweep is not None else 7, 5), layout="constrained")
    ax = fig.subplots()
    for row in table.itertuples():
        i, j = filters.index(row.filter), settings.index(row.setting)
        color = _CATEGORICAL[i % len(_CATEGORICAL)]
        ax.errorbar(
            row.dmin_km_mean, row.rate, xerr=row.dmin_km_sem,
            yerr=[[row.rate - row.rate_lo], [row.rate_hi - row.rate]],
            color=color, marker=_MARKERS[j % len(_MARKERS)], ms=8, capsize=3, lw=1.2,
            ls="none", label=f"{row.filter} ({row.setting})",
            mfc=color if j == 0 else "white", mew=1.5, clip_on=False,
        )  # fmt: skip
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
            style = (
                {"marker": "x", "color": "k"} if j < 0
                else {"marker": _MARKERS[j % len(_MARKERS)], "edgecolors": "k",
                      "facecolors": "k" if j == 0 else "white"}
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
    # two legends of markers alone (no error bars through them): colour = filter, shape
    # and fill = setting (filled for the first, open for the others)
    colours = [Line2D([], [], color=_CATEGORICAL[i % len(_CATEGORICAL)], marker="o",
                      ls="none", ms=8, label=key)
               for i, key in enumerate(filters)]  # fmt: skip
    if sweep is not None:
        colours.append(Line2D([], [], color="k", marker="o", ms=5, ls="none", label="sweep"))
    shapes = [Line2D([], [], color="0.3", marker=_MARKERS[j % len(_MARKERS)], ls="none", ms=8,
                     mfc="0.3" if j == 0 else "white", mew=1.5, label=setting.upper())
              for j, setting in enumerate(settings)]  # fmt: skip
    first = ax.legend(handles=colours, title="filter", fontsize=8, loc="upper right")
    ax.add_artist(first)
    ax.legend(handles=shapes, title="setting", fontsize=8, loc="center right")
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


def _number_sweep(
    ax: Axes, x: np.ndarray, y: np.ndarray, labels: Sequence[str], title: str
) -> None:
    """Number the sweep points by distinct label (1, 2, ... in order of appearance), with
    the key (``title``) right of the axes and one label per group of coinciding points."""
    names = list(dict.fromkeys(labels))
    numbers = [names.index(label) + 1 for label in labels]
    together = coinciding_labels(x, y, numbers, ax.get_xlim(), ax.get_ylim())
    add_point_key(ax, names, title, coinciding=together)
    label_points(ax, x, y, numbers)


# --------------------------------------------------------------------------- theory


def fig_theory(results: pd.DataFrame) -> Figure:
    """Mean fraction of vessel-steps meeting the energy conditions, per filter and setting.

    One panel per column of :data:`THEORY_COLUMNS` present in ``results``: bars of the mean
    over successful runs (NaN left out), settings side by side; each bar has the gid
    ``"<column>|<filter>|<setting>"``. :class:`FigureSkipped` if no column is present.
    """
    columns = [c for c in THEORY_COLUMNS if c in results]
    if not columns:
        raise FigureSkipped(f"theory: results have none of the columns {list(THEORY_COLUMNS)}")
    ok = _require(results, columns, "theory")
    filters, settings = _order(ok)
    offsets, w = _slots(len(filters), len(settings))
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
                    i + offsets[j], value, width=w, color=_SETTING_COLORS[j % len(_SETTING_COLORS)],
                    gid=f"{col}|{key}|{setting}",
                    hatch="//" if vacuous else None, alpha=0.45 if vacuous else 1.0,
                )  # fmt: skip
                text = "vacuous" if vacuous else percent_label(value)
                ax.bar_label(bars, labels=[text], fontsize=7)
        ax.set_xticks(np.arange(len(filters)), filters)
        ax.set(ylim=(0, 1.15), ylabel=f"fraction of vessel-steps: {THEORY_COLUMNS[col]}")
        ax.grid(axis="y", alpha=0.3)
        handles = [Patch(color=_SETTING_COLORS[j % len(_SETTING_COLORS)], label=st.upper())
                   for j, st in enumerate(settings)]  # fmt: skip
        ax.legend(handles=handles, fontsize=8, title="setting")
    n = ok["mission"].nunique()
    title = f"energy-decrease condition (paper Eq. 10), means over {n} missions"
    if vacuous_any:
        title += "\nhatched: vacuous (Eq. 10 never held, so the implication had no case)"
    fig.suptitle(title)
    return fig


def percent_label(value: float) -> str:
    """A fraction as a bar label in percent that hides no small value: "0 %" only for 0,
    "< 0.1 %" below a thousandth, else three significant digits ("0.42 %", "53.2 %")."""
    if value == 0.0:
        return "0 %"
    if 0.0 < value < 1e-3:
        return "< 0.1 %"
    return f"{100.0 * value:.3g} %"


# --------------------------------------------------------------------------- Fig. 5


def fig_mission_example(
    trajs: Mapping[str, xr.Dataset],
    field: CurrentField,
    snapshot_time: float | None = None,
    *,
    resolution: int = 120,
    setting: str | None = None,
    note: str | None = None,
) -> Figure:
    """One mission's trajectories under several filters, side by side (Fig. 5).

    Each panel is :func:`safeswarm.plotting.draw_trajectories` over the current speed at
    ``snapshot_time`` (default: the mission start t0), all on one extent (the union of the
    panels' :func:`~safeswarm.plotting.trajectory_extent`), with the colorbars of
    :func:`~safeswarm.plotting.add_trajectory_colorbars` under the panels. Panel titles give
    the filter and whether the fleet disconnected or collided; the title names the mission,
    the ``setting`` (e.g. "hc-hc", shown upper case) and, on a second line, ``note`` (why
    this mission is shown).
    """
    if not trajs:
        raise ValueError("fig_mission_example: no trajectories")
    missions = [trajectory_mission(t) for t in trajs.values()]
    if any(m != missions[0] for m in missions[1:]):
        raise ValueError("fig_mission_example: the trajectories are of different missions")
    mission = missions[0]
    t0 = mission.t0 if snapshot_time is None else snapshot_time
    boxes = np.array([trajectory_extent(t, field) for t in trajs.values()])
    extent = (boxes[:, 0].min(), boxes[:, 1].max(), boxes[:, 2].min(), boxes[:, 3].max())
    height = 4.8  # of a panel [in]
    width = float(np.clip(height * (extent[1] - extent[0]) / (extent[3] - extent[2]), 3, 9))
    fig = Figure(figsize=(width * len(trajs) + 1.0, height + 2.0), layout="compressed")
    axes = np.atleast_1d(fig.subplots(1, len(trajs), sharex=True, sharey=True))
    for ax, (key, traj) in zip(axes, trajs.items(), strict=True):
        art = draw_trajectories(
            ax, traj, field, snapshot_time=t0, extent=extent, resolution=resolution
        )
        m = evaluate(traj, trajectory_params(traj))
        flags = [name for name in ("disconnection", "collision") if m[name]]
        status = ", ".join(flags) if flags else "connected, no collision"
        ax.set_title(f"{key}: {status}", fontsize="medium")
    hours = (t0 - mission.t0) / 3600.0
    add_trajectory_colorbars(list(axes), art, f"current speed at t0 + {hours:.1f} h [m/s]")
    for ax in axes[1:]:
        ax.set_ylabel("")
    axes[-1].legend(handles=trajectory_legend_handles(), loc="upper right", fontsize=8)
    where = f"{mission.name or 'mission'}" + (f", {setting.upper()}" if setting else "")
    title = f"{where}: {mission.n_agents} vessels, {mission.duration / 3600:.0f} h"
    fig.suptitle(title + (f"\n{note}" if note else ""))
    return fig


def fig_energy(traj: xr.Dataset, title: str | None = None) -> Figure:
    """Tension energy H(t) and the fraction of vessels meeting Eq. 10 over time.

    :func:`safeswarm.theory.energy_check` on the trajectory's own parameters, drawn by
    :func:`safeswarm.theory.plot_energy` under ``title`` (default: the filter's name).
    """
    return plot_energy(energy_check(traj), title=title)


def choose_example_mission(
    results: pd.DataFrame, setting: str = "hc-hc", a: str = "passthrough", b: str = "lisic"
) -> int:
    """A mission that shows the difference between filters ``a`` and ``b`` in ``setting``.

    Among the missions where both ran successfully: those where ``a`` disconnects and ``b``
    does not, if any, else all; of these, the one with the largest IPM(a) - IPM(b) (NaN
    counts as -inf), the smallest mission index on ties.

    Raises
    ------
    ValueError
        No mission where both filters ran successfully in ``setting``.
    """
    both, contrast = _pair_outcomes(results, setting, a, b)
    pool = both[contrast] if contrast.any() else both
    diff = (pool["ipm_a"] - pool["ipm_b"]).astype(float).fillna(-np.inf)
    return int(diff.index[int(np.argmax(diff.to_numpy()))])


def example_note(results: pd.DataFrame, setting: str, a: str, b: str) -> str:
    """Why :func:`choose_example_mission` picks its mission, for the example's title:
    "chosen: a disconnects, b does not; largest IPM(a) - IPM(b)", or without such a
    mission "chosen: largest IPM(a) - IPM(b) (no mission where a disconnects and b does
    not)"."""
    _, contrast = _pair_outcomes(results, setting, a, b)
    if contrast.any():
        return (
            f"chosen: {a} disconnects, {b} does not; of such missions, largest IPM({a}) − IPM({b})"
        )
    return (
        f"chosen: largest IPM({a}) − IPM({b}) (no mission where {a} disconnects and {b} does not)"
    )


def _pair_outcomes(
    results: pd.DataFrame, setting: str, a: str, b: str
) -> tuple[pd.DataFrame, pd.Series]:
    """Per mission where ``a`` and ``b`` both ran successfully in ``setting`` (sorted by
    mission): their ``disconnection_a/_b`` and ``ipm_a/_b``, and whether ``a``
    disconnected and ``b`` did not (bool Series)."""
    ok = ok_rows(results)
    ok = ok[ok["setting"] == setting]
    cols = ["disconnection", "ipm"]
    ra = ok[ok["filter"] == a].set_index("mission")[cols]
    rb = ok[ok["filter"] == b].set_index("mission")[cols]
    both = ra.add_suffix("_a").join(rb.add_suffix("_b"), how="inner").sort_index()
    if both.empty:
        raise ValueError(f"no mission where both {a!r} and {b!r} ran successfully in {setting!r}")
    contrast = both["disconnection_a"].fillna(False) & ~both["disconnection_b"].fillna(True)
    return both, contrast.astype(bool)


# --------------------------------------------------------------------------- run dir


def _example_trajectories(
    run: Run, index: int, setting: str, keys: Sequence[str]
) -> tuple[dict[str, xr.Dataset], CurrentField]:
    """Saved trajectories of mission ``index`` (and its truth field), else a replay."""
    saved = {k: run.trajectory(index, setting, k) for k in keys}
    trajs = {k: traj for k, traj in saved.items() if traj is not None}
    if len(trajs) == len(saved):
        return trajs, build_world(run.spec).truth(run.missions[index], index, run.spec.seed)
    trajs, truth = replay(run.root, index, setting, list(keys))
    return {k: trajs[k] for k in keys}, truth


def _read_sweep(
    sweep: pd.DataFrame | str | Path | Sequence[str | Path] | None,
) -> pd.DataFrame | None:
    """The sweep points; a table of :func:`analysis.sweep.sweep` (grid points as ``filter``
    keys, one row per setting) gets ``label`` = its ``filter`` (the grid point). A list or
    tuple of paths gives the points of all of them."""
    if sweep is None:
        return None
    if isinstance(sweep, list | tuple):  # several sweeps: their points together
        return pd.concat([_read_sweep(one) for one in sweep], ignore_index=True)
    if not isinstance(sweep, pd.DataFrame):
        path = Path(sweep)
        sweep = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    if "label" not in sweep and {"filter", "setting"} <= set(sweep):
        sweep = sweep.assign(label=sweep["filter"])
    return sweep


def make_figures(
    run: Run | str | Path,
    out_dir: str | Path,
    formats: Sequence[str] = ("png", "pdf"),
    example: int | None = None,
    sweep: pd.DataFrame | str | Path | Sequence[str | Path] | None = None,
    *,
    setting: str = "hc-hc",
    pair: tuple[str, str] = ("passthrough", "lisic"),
    names: Sequence[str] = FIGURES,
) -> dict[str, list[Path]]:
    """Write every figure of :data:`FIGURES` that the run directory allows.

    Parameters
    ----------
    run : Run or path
        A finished run directory of :func:`safeswarm.experiment.run_study`.
    out_dir : path
        Where ``<name>.<format>`` files go (created).
    formats : sequence of str
        File formats (suffixes understood by matplotlib).
    example : int, optional
        Mission shown in ``example`` and ``energy``; default :func:`choose_example_mission`.
    sweep : DataFrame, path (CSV / parquet) or list of paths, optional
        Extra points for :func:`fig_tradeoff` (of every file in a list).
    setting, pair : str, (str, str)
        Setting and the two filters of the example; ``energy`` shows the second filter.
    names : sequence of str
        The figures to make, a subset of :data:`FIGURES` (default: all).

    Returns
    -------
    dict
        Figure name -> written paths. A figure that cannot be drawn (no geographic frame
        needed, a missing column, no trajectories) is left out, with a one-line note on
        stderr.
    """
    unknown = sorted(set(names) - set(FIGURES))
    if unknown:
        raise ValueError(f"make_figures: unknown figure names {unknown}; known: {list(FIGURES)}")
    run = run if isinstance(run, Run) else Run.open(run)
    out = Path(out_dir)
    spec, missions, results = run.spec, run.missions, run.results
    cache: dict[str, tuple[dict[str, xr.Dataset], CurrentField]] = {}
    chosen: dict[str, Any] = {}  # the example's mission index and why, once chosen

    def trajectories() -> tuple[dict[str, xr.Dataset], CurrentField]:
        if "example" not in cache:
            if setting not in set(results["setting"]):
                raise FigureSkipped(f"the results have no setting {setting!r}")
            absent = [k for k in pair if k not in set(results["filter"])]
            if absent:
                raise FigureSkipped(f"the results have no filter(s) {absent}")
            index, note = example, "mission chosen by the caller"
            if index is None:
                try:
                    index = choose_example_mission(results, setting, *pair)
                except ValueError as err:
                    raise FigureSkipped(str(err)) from err
                note = example_note(results, setting, *pair)
            if not 0 <= index < len(missions):
                raise FigureSkipped(f"mission {index} is not in the run ({len(missions)} missions)")
            cache["example"] = _example_trajectories(run, index, setting, pair)
            chosen.update(index=index, note=note)
        return cache["example"]

    def example_fig() -> Figure:
        trajs, field = trajectories()
        return fig_mission_example(trajs, field, setting=setting, note=chosen["note"])

    def energy_fig() -> Figure:
        traj = trajectories()[0][pair[1]]
        where = f"mission {chosen['index']}, {setting.upper()}, the example figure's mission"
        return fig_energy(traj, title=f"energy check: {pair[1]}, {where}")

    makers: dict[str, Callable[[], Figure]] = {
        "potential": lambda: fig_potential(spec.swarm),
        # a mission whose sampling failed has no Mission (None): nothing to draw
        "missions": lambda: fig_missions([m for m in missions if m is not None]),
        "distributions": lambda: fig_distributions(results),
        "tradeoff": lambda: fig_tradeoff(results, _read_sweep(sweep)),
        "theory": lambda: fig_theory(results),
        "example": example_fig,
        "energy": energy_fig,
    }
    written: dict[str, list[Path]] = {}
    for name in (n for n in FIGURES if n in names):
        try:
            fig = makers[name]()
        except FigureSkipped as err:
            reason = str(err).removeprefix(f"{name}: ")
            print(f"figures: skipped {name}: {reason}", file=sys.stderr)
            continue
        written[name] = [save_figure(fig, out / f"{name}.{fmt}") for fmt in formats]
    return written
