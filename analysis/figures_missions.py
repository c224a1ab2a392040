"""Figures of the model and of single missions (paper Figs. 2, 3 and 5).

The pair potential (paper Fig. 2), the missions on a map (Fig. 3), one mission under several filters
(Fig. 5) and its tension energy H(t) with the Eq. 10 check over time.

:func:`choose_example_mission` picks the mission of the example: one where filter a
disconnects and b does not, if any, with the largest IPM(a) - IPM(b); :func:`example_note`
says why, for the figure's title.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np
import pandas as pd
import xarray as xr
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from safeswarm.analysis.figures_base import CATEGORICAL, FigureSkipped, ok_runs
from safeswarm.config import SwarmParams
from safeswarm.evaluation.metrics import evaluate
from safeswarm.evaluation.theory import energy_check
from safeswarm.missions import Mission
from safeswarm.ocean.base import CurrentField
from safeswarm.potential import DEFAULT_LENGTH_SCALE, PairPotential
from safeswarm.trajectory import trajectory_mission, trajectory_params
from safeswarm.viz import (
    add_trajectory_colorbars,
    draw_trajectories,
    mission_legend_handles,
    plot_energy,
    plot_missions,
    trajectory_extent,
    trajectory_legend_handles,
)
from safeswarm.viz.style import LINK_COLOR, LINK_WIDTH, START_COLOR, TARGET_COLOR

__all__ = [
    "choose_example_mission",
    "example_note",
    "fig_energy",
    "fig_mission_example",
    "fig_missions",
    "fig_potential",
]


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
            d / 1e3, psi, lw=1.5, color=CATEGORICAL[i % len(CATEGORICAL)],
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

    Geographic missions (all with a frame): :func:`safeswarm.viz.plot_missions`, an
    equirectangular lon/lat map with land and coastline. Metric missions (no frame): fleet
    starts (dots) and target disks (circles) in km of the world's frame, a thin line (gid
    ``"fleet-target-link"``) from each fleet's centroid to its target, the legend of
    :func:`~safeswarm.viz.mission_legend_handles`. Mixed lists raise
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

    Each panel is :func:`safeswarm.viz.draw_trajectories` over the current speed at
    ``snapshot_time`` (default: the mission start t0), all on one extent (the union of the
    panels' :func:`~safeswarm.viz.trajectory_extent`), with the colorbars of
    :func:`~safeswarm.viz.add_trajectory_colorbars` under the panels. Panel titles give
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

    :func:`safeswarm.evaluation.theory.energy_check` on the trajectory's own parameters, drawn by
    :func:`safeswarm.viz.plot_energy` under ``title`` (default: the filter's name).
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
    """Why :func:`choose_example_mission` picks its mission, for the example's title.

    "chosen: a disconnects, b does not; largest IPM(a) - IPM(b)", or without such a mission "chosen:
    largest IPM(a) - IPM(b) (no mission where a disconnects and b does not)".
    """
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
    """Per mission where ``a`` and ``b`` both ran successfully in ``setting``: their metrics.

    Sorted by mission: their ``disconnection_a/_b`` and ``ipm_a/_b``, and whether ``a`` disconnected
    and ``b`` did not (bool Series).
    """
    ok = ok_runs(results)
    ok = ok[ok["setting"] == setting]
    cols = ["disconnection", "ipm"]
    ra = ok[ok["filter"] == a].set_index("mission")[cols]
    rb = ok[ok["filter"] == b].set_index("mission")[cols]
    both = ra.add_suffix("_a").join(rb.add_suffix("_b"), how="inner").sort_index()
    if both.empty:
        raise ValueError(f"no mission where both {a!r} and {b!r} ran successfully in {setting!r}")
    contrast = both["disconnection_a"].fillna(False) & ~both["disconnection_b"].fillna(True)
    return both, contrast.astype(bool)
