"""Figures of single missions and of sets of missions (matplotlib, no display needed).

Plotting lives here, never inside controllers. ``plot_*`` functions take a trajectory
Dataset (or missions) and return a matplotlib Figure built with the object-oriented API (no
pyplot, no global backend state); :func:`draw_trajectories` draws into a given Axes so that
several trajectories can share one Figure. The study figures of ``analysis`` share the legend
proxies of trajectory maps and mission maps.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import matplotlib
import numpy as np
import xarray as xr
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.collections import PathCollection, QuadMesh
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch

from safeswarm import graph
from safeswarm.ocean.base import CurrentField
from safeswarm.ocean.land import land_mask
from safeswarm.trajectory import trajectory_mission, trajectory_params
from safeswarm.viz.labels import figure_of
from safeswarm.viz.style import (
    ISOLATION_CMAP,
    LAND_COLOR,
    LINK_COLOR,
    LINK_WIDTH,
    SPEED_CMAP,
    START_COLOR,
    TARGET_COLOR,
)

__all__ = [
    "TrajectoryArtists",
    "add_trajectory_colorbars",
    "draw_trajectories",
    "mission_legend_handles",
    "plot_missions",
    "plot_trajectories",
    "trajectory_extent",
    "trajectory_legend_handles",
]


def trajectory_extent(
    traj: xr.Dataset, field: CurrentField, margin: float = 10.0
) -> tuple[float, float, float, float]:
    """Plot extent (xmin, xmax, ymin, ymax) [km] of a trajectory and its target disk.

    The bounding box of all recorded positions and the target disk, grown by ``margin``
    [km] on every side and clipped to the field's spatial domain.
    """
    mission = trajectory_mission(traj)
    pos = traj.position.values / 1e3  # km
    target = np.array(mission.target) / 1e3
    radius = mission.target_radius / 1e3
    lo = np.minimum(pos.min(axis=(0, 1)), target - radius) - margin
    hi = np.maximum(pos.max(axis=(0, 1)), target + radius) + margin
    dom = field.domain
    lo = np.maximum(lo, np.array([dom.x[0], dom.y[0]]) / 1e3)
    hi = np.minimum(hi, np.array([dom.x[1], dom.y[1]]) / 1e3)
    return (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))


@dataclass(frozen=True)
class TrajectoryArtists:
    """What :func:`draw_trajectories` drew that a caller may attach a colorbar to.

    Attributes
    ----------
    speed : QuadMesh
        The current-speed background [m/s].
    isolation : PathCollection
        The end markers, coloured by the fraction of time each vessel was isolated.
    snapshot_time : float
        Time of the current snapshot [s].
    """

    speed: QuadMesh
    isolation: PathCollection
    snapshot_time: float


def draw_trajectories(
    ax: Axes,
    traj: xr.Dataset,
    field: CurrentField,
    *,
    snapshot_time: float | None = None,
    extent: tuple[float, float, float, float] | None = None,
    resolution: int = 120,
) -> TrajectoryArtists:
    """Draw trajectories over a current snapshot into ``ax`` (no colorbars, no legend).

    The background is the current speed |v| at ``snapshot_time`` (default: the first
    recorded instant) in shades of grey with streamlines; each vessel's path and its
    start (circle) and end (cross) markers are coloured by the fraction of recorded
    instants at which it had no neighbour within R_com (degree 0 in the threshold graph).
    The target disk is a dashed circle. ``extent`` [km] defaults to
    :func:`trajectory_extent`. :func:`trajectory_legend_handles` and
    :func:`add_trajectory_colorbars` explain the marks.
    """
    params = trajectory_params(traj)
    mission = trajectory_mission(traj)
    pos = traj.position.values / 1e3  # km
    t = float(traj.time[0]) if snapshot_time is None else snapshot_time
    if extent is None:
        extent = trajectory_extent(traj, field)
    gx, gy = np.meshgrid(
        np.linspace(extent[0], extent[1], resolution), np.linspace(extent[2], extent[3], resolution)
    )
    nodes = np.column_stack([gx.ravel(), gy.ravel()]) * 1e3
    vel = field.velocity(t, nodes).reshape(*gx.shape, 2)
    speed = np.hypot(vel[..., 0], vel[..., 1])

    top = float(np.nanmax(speed)) if np.any(speed > 0) else 1.0
    mesh = ax.pcolormesh(
        gx, gy, speed, cmap=SPEED_CMAP, vmin=0.0, vmax=top, shading="auto", rasterized=True
    )
    ax.streamplot(gx, gy, vel[..., 0], vel[..., 1], color="0.4", density=1.2, linewidth=0.5)

    isolated = graph.degree(graph.adjacency(traj.position.values, params.r_com)) == 0
    frac = isolated.mean(axis=0)
    cmap = matplotlib.colormaps[ISOLATION_CMAP]
    for i in range(pos.shape[1]):
        ax.plot(pos[:, i, 0], pos[:, i, 1], color=cmap(frac[i]), lw=1.0, alpha=0.9)
    style = {
        "c": frac,
        "cmap": cmap,
        "vmin": 0,
        "vmax": 1,
        "edgecolors": "k",
        "linewidths": 0.4,
        "zorder": 3,
    }
    ax.scatter(pos[0, :, 0], pos[0, :, 1], s=18, marker="o", **style)
    sc = ax.scatter(pos[-1, :, 0], pos[-1, :, 1], s=30, marker="X", **style)
    ax.add_patch(
        Circle(
            np.array(mission.target) / 1e3,
            mission.target_radius / 1e3,
            fill=False,
            ls="--",
            color=TARGET_COLOR,
            lw=1.5,
        )
    )
    ax.set(
        xlim=extent[:2],
        ylim=extent[2:],
        xlabel="x [km]",
        ylabel="y [km]",
        aspect="equal",
        title=f"{traj.attrs.get('filter', '')}: {pos.shape[1]} vessels, "
        f"{(float(traj.time[-1]) - float(traj.time[0])) / 3600:.0f} h",
    )
    return TrajectoryArtists(mesh, sc, t)


def trajectory_legend_handles() -> list[Artist]:
    """Legend proxies of :func:`draw_trajectories`'s marks, in neutral colours.

    "start" (white circle) and "end" (grey cross) with black edges, since the markers
    themselves take each vessel's colour; "target disk" (dashed circle outline).
    """
    return [
        Line2D([], [], ls="none", marker="o", ms=5, mfc="white", mec="k", mew=0.8, label="start"),
        Line2D([], [], ls="none", marker="X", ms=7, mfc="0.6", mec="k", mew=0.8, label="end"),
        Line2D([], [], color=TARGET_COLOR, ls="--", lw=1.5, label="target disk"),
    ]


def add_trajectory_colorbars(
    axes: Sequence[Axes], art: TrajectoryArtists, speed_label: str
) -> None:
    """Horizontal colorbars under maps drawn by :func:`draw_trajectories`.

    With one map both colorbars (current speed [m/s], fraction of time isolated) lie under
    it, one above the other; with several maps the speed colorbar lies under the first
    and the isolation colorbar under the last. Each is as wide as the map it belongs to
    when the figure uses the "compressed" layout (which shrinks the colorbar with the
    fixed-aspect map).
    """
    fig = figure_of(axes[0])
    first, last = axes[0], axes[-1]
    style: dict[str, Any] = {"location": "bottom", "fraction": 0.05, "aspect": 40, "pad": 0.02}
    fig.colorbar(art.speed, ax=first, label=speed_label, **style)
    iso = fig.colorbar(art.isolation, ax=last, label="fraction of time isolated [-]", **style)
    if iso.solids is not None:
        iso.solids.set_rasterized(True)


def plot_trajectories(traj: xr.Dataset, field: CurrentField, **view: Any) -> Figure:
    """Trajectories over a current snapshot, vessels coloured by time spent isolated.

    One Axes drawn by :func:`draw_trajectories` (``view``: its keyword arguments
    ``snapshot_time``, ``extent``, ``resolution``), with colorbars for the current speed and
    the fraction of time isolated under it (:func:`add_trajectory_colorbars`), and a legend
    of neutral proxies (:func:`trajectory_legend_handles`).
    """
    extent = view.pop("extent", None) or trajectory_extent(traj, field)
    ratio = (extent[3] - extent[2]) / (extent[1] - extent[0])
    width = 7.0
    height = float(np.clip(width * ratio, 3.0, 9.0)) + 1.6  # the map, then the colorbars
    fig = Figure(figsize=(width, height), layout="compressed")
    ax = fig.subplots()
    art = draw_trajectories(ax, traj, field, extent=extent, **view)
    hours = (art.snapshot_time - trajectory_mission(traj).t0) / 3600.0
    add_trajectory_colorbars([ax], art, f"current speed at t0 + {hours:.1f} h [m/s]")
    ax.legend(handles=trajectory_legend_handles(), loc="upper right", fontsize=8)
    return fig


# --------------------------------------------------------------------------- mission maps


def mission_legend_handles(*, land: bool = False) -> list[Artist]:
    """Legend proxies of a missions map.

    "fleet starts" (dots), "target disk" (circle outline), "fleet-to-target link" (thin line from
    the fleet's centroid to its target), and with ``land`` the land fill and its coastline.
    """
    handles: list[Artist] = [
        Line2D([], [], ls="none", marker="o", ms=3, color=START_COLOR, label="fleet starts"),
        Line2D([], [], ls="none", marker="o", ms=8, mfc="none", mec=TARGET_COLOR,
               label="target disk"),
        Line2D([], [], color=LINK_COLOR, lw=LINK_WIDTH, label="fleet-to-target link"),
    ]  # fmt: skip
    if land:
        handles.append(Patch(fc=LAND_COLOR, ec="k", lw=0.5, label="land (GSHHG), coastline"))
    return handles


def plot_missions(
    missions: list,
    extent: tuple[float, float, float, float] = (-98.0, -76.4, 18.1, 32.0),
    resolution: float = 0.05,
) -> Figure:
    """Sampled missions on a lon/lat map with GSHHG land and coastline (the paper's Fig. 3).

    An equirectangular (equidistant cylindrical) map with its standard parallel phi0 at the
    extent's mean latitude: x = lon, y = lat drawn with aspect 1 / cos(phi0), so that
    distances at phi0 are true in every direction. Land is filled where
    :func:`safeswarm.ocean.land.land_mask` is true on a ``resolution`` [deg] raster, with
    the 0.5 contour of the mask as coastline. Each mission's fleet start positions are
    dots, its target disk a circle and a thin line (gid ``"fleet-target-link"``) joins the
    fleet's centroid to the target centre. The missions need a frame (geographic missions).
    """
    lon = np.arange(extent[0], extent[1] + 1e-9, resolution)
    lat = np.arange(extent[2], extent[3] + 1e-9, resolution)
    land = land_mask(lon, lat)
    phi0 = float(np.mean(extent[2:]))
    fig = Figure(figsize=(9, 6.5), layout="constrained")
    ax = fig.subplots()
    ax.pcolormesh(
        lon, lat, np.where(land, 1.0, np.nan), cmap=ListedColormap([LAND_COLOR]),
        shading="auto", rasterized=True,
    )  # fmt: skip
    ax.contour(lon, lat, land.astype(float), levels=[0.5], colors="k", linewidths=0.5)
    theta = np.linspace(0, 2 * np.pi, 60)
    for m in missions:
        if m.frame is None:
            raise ValueError(f"plot_missions: mission {m.name!r} has no geographic frame")
        c_lon, c_lat = m.frame.to_lonlat(
            m.target[0] + m.target_radius * np.cos(theta),
            m.target[1] + m.target_radius * np.sin(theta),
        )
        ax.plot(c_lon, c_lat, color=TARGET_COLOR, lw=0.8)
        centre = m.starts.mean(axis=0)
        l_lon, l_lat = m.frame.to_lonlat(
            np.array([centre[0], m.target[0]]), np.array([centre[1], m.target[1]])
        )
        ax.plot(l_lon, l_lat, color=LINK_COLOR, lw=LINK_WIDTH, gid="fleet-target-link", zorder=1.5)
        s_lon, s_lat = m.frame.to_lonlat(m.starts[:, 0], m.starts[:, 1])
        ax.scatter(s_lon, s_lat, s=2, color=START_COLOR, lw=0, zorder=2)
    hemisphere = "N" if phi0 >= 0 else "S"
    ax.set(
        xlim=extent[:2],
        ylim=extent[2:],
        xlabel="longitude [°E]",
        ylabel="latitude [°N]",
        aspect=1.0 / np.cos(np.deg2rad(phi0)),
        title=f"{len(missions)} missions; equirectangular map, standard parallel "
        f"{abs(phi0):.1f}°{hemisphere}",
    )
    ax.legend(handles=mission_legend_handles(land=True), loc="upper right", fontsize=8)
    return fig
