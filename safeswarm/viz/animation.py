"""Animations of missions: the fleet and its links over the evolving currents.

:func:`link_states` classifies the links of one configuration (a pure function of
positions); :class:`MissionFrames` draws one or more trajectories of the same mission side by
side on shared axes and redraws them at any frame; :func:`animate_missions` writes the frames
as a GIF (matplotlib's PillowWriter, every frame on one palette that holds the link colours
exactly) and, where ffmpeg exists, an MP4. Figures use the object-oriented API (no pyplot);
the colours are the Okabe–Ito palette, safe for colour-blind readers, and each link state
has its own colour and line style (:data:`LINK_STYLE`).
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Mapping
from enum import IntEnum
from pathlib import Path
from typing import NamedTuple

import matplotlib
import numpy as np
import xarray as xr
from matplotlib.animation import (
    AbstractMovieWriter,
    FFMpegWriter,
    FuncAnimation,
    writers,
)
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PathCollection, QuadMesh
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from matplotlib.quiver import Quiver

from safeswarm import graph
from safeswarm.ocean.base import CurrentField
from safeswarm.trajectory import trajectory_mission, trajectory_params
from safeswarm.viz.gif import SharedPaletteGifWriter, nearest_palette_index
from safeswarm.viz.missions import trajectory_extent
from safeswarm.viz.style import OKABE_ITO

__all__ = [
    "GIF_COLOURS",
    "LINK_STYLE",
    "OKABE_ITO_NAMED",
    "FrameLinks",
    "LinkState",
    "LinkStyle",
    "MissionFrames",
    "SharedPaletteGifWriter",
    "animate_missions",
    "ffmpeg_available",
    "frame_times",
    "link_states",
    "nearest_palette_index",
    "shared_extent",
]

#: The Okabe–Ito colours (:data:`safeswarm.viz.style.OKABE_ITO`) by name.
OKABE_ITO_NAMED: dict[str, str] = dict(
    zip(
        ("blue", "orange", "bluish green", "vermillion", "reddish purple", "sky blue",
         "yellow", "black"),
        OKABE_ITO,
        strict=True,
    )
)  # fmt: skip


class LinkState(IntEnum):
    """State of a link (a pair within R_com) of the threshold graph."""

    LINKED = 0  #: R_coll < d <= s R_com
    STRETCHED = 1  #: s R_com < d < R_com: near breaking
    COLLIDING = 2  #: d <= R_coll: a collision


#: Number of flat bands of the current-speed background.
SPEED_LEVELS = 8


class LinkStyle(NamedTuple):
    """How the links of one :class:`LinkState` are drawn, in every frame and in the legend."""

    color: str
    linestyle: str
    label: str


#: Colour, line style and legend label of each link state: no two states share either.
#: Colliding vessels are also ringed in their links' colour (a link of d <= R_coll is too short
#: to see at the scale of a fleet).
LINK_STYLE: dict[LinkState, LinkStyle] = {
    LinkState.LINKED: LinkStyle(OKABE_ITO_NAMED["blue"], "-", "link"),
    LinkState.STRETCHED: LinkStyle(OKABE_ITO_NAMED["orange"], "--", "link near breaking"),
    LinkState.COLLIDING: LinkStyle(OKABE_ITO_NAMED["reddish purple"], ":", "collision"),
}
#: Line width [pt] of the links.
LINK_WIDTH = 1.8


class FrameLinks(NamedTuple):
    """The links of one configuration.

    Attributes
    ----------
    i, j : int arrays (E,)
        End points, i < j, in lexicographic order.
    segments : float array (E, 2, 2)
        ``segments[e] = (q_i, q_j)``, in the units of the positions.
    state : int8 array (E,)
        :class:`LinkState` of each link.
    """

    i: np.ndarray
    j: np.ndarray
    segments: np.ndarray
    state: np.ndarray


def link_states(xy: np.ndarray, r_com: float, r_coll: float, stretch: float = 0.8) -> FrameLinks:
    r"""Links {i < j : d_ij < R_com} of positions (N, 2) and their states.

    With d_ij = |q_i - q_j| a link is

    .. math::

        \text{COLLIDING if } d_{ij} \le R_{coll}, \quad
        \text{STRETCHED if } s R_{com} < d_{ij} < R_{com}, \quad
        \text{LINKED otherwise;}

    the edges are those of :func:`safeswarm.graph.threshold_pairs` (the threshold graph) and
    collisions use the metrics' test d <= R_coll.
    """
    xy = np.asarray(xy, dtype=float)
    i, j, d = graph.threshold_pairs(xy, r_com)
    state = np.full(d.shape, LinkState.LINKED, dtype=np.int8)
    state[d > stretch * r_com] = LinkState.STRETCHED
    state[d <= r_coll] = LinkState.COLLIDING
    return FrameLinks(i, j, np.stack([xy[i], xy[j]], axis=1).reshape(-1, 2, 2), state)


def frame_times(trajs: Mapping[str, xr.Dataset], frames: int) -> np.ndarray:
    """At most ``frames`` instants [s], evenly spread over the recorded times of ``trajs``.

    The instants are the recorded times of the longest trajectory at indices
    round(k (T - 1) / (F - 1)), k = 0..F-1 (F = min(frames, T)), so the first and last
    recorded instants are always shown.
    """
    if frames < 1:
        raise ValueError(f"frames: must be at least 1, got {frames}")
    times = max((t.time.values for t in trajs.values()), key=len)
    n = min(frames, len(times))
    return times[np.unique(np.round(np.linspace(0, len(times) - 1, n)).astype(int))]


def shared_extent(
    trajs: Mapping[str, xr.Dataset], field: CurrentField
) -> tuple[float, float, float, float]:
    """The union (xmin, xmax, ymin, ymax) [km] of the panels' :func:`trajectory_extent`."""
    boxes = np.array([trajectory_extent(t, field) for t in trajs.values()])
    lo, hi = boxes.min(axis=0), boxes.max(axis=0)
    return (float(lo[0]), float(hi[1]), float(lo[2]), float(hi[3]))


class _Panel(NamedTuple):
    """The artists of one panel that change from frame to frame."""

    key: str
    ax: Axes
    speed: QuadMesh
    quiver: Quiver
    trails: LineCollection
    links: tuple[LineCollection, ...]  #: one per LinkState, in its order
    dots: PathCollection
    rings: PathCollection


class MissionFrames:
    """One mission under several filters, side by side on shared axes, at any frame.

    Each panel shows the vessels (dots) with their paths so far, the links of
    :func:`link_states` in their state's :data:`LINK_STYLE` (one line collection per state),
    colliding vessels ringed in the colliding links' colour, and the target disk,
    over the current speed |v(t, x)| of ``field`` at the frame's time t (with a coarse quiver
    of v); the figure's title is the time since the mission start, "t = 12.0 h".

    Parameters
    ----------
    trajs : mapping of str to Dataset
        Panel title -> trajectory; all of the same mission.
    field : CurrentField
        The truth field that moved the vessels.
    frames : int
        At most this many frames (see :func:`frame_times`).
    resolution : int
        Grid points per axis of the current-speed background.
    """

    def __init__(
        self,
        trajs: Mapping[str, xr.Dataset],
        field: CurrentField,
        *,
        frames: int = 120,
        resolution: int = 80,
    ) -> None:
        if not trajs:
            raise ValueError("MissionFrames: no trajectories")
        missions = [trajectory_mission(t) for t in trajs.values()]
        if any(m != missions[0] for m in missions[1:]):
            raise ValueError("MissionFrames: the trajectories are of different missions")
        self.trajs = dict(trajs)
        self.mission = missions[0]
        self.params = trajectory_params(next(iter(trajs.values())))
        self.times = frame_times(trajs, frames)
        self.extent = shared_extent(trajs, field)
        self._positions = {k: t.position.values / 1e3 for k, t in trajs.items()}  # km
        self._grid, self._speed, self._vel = self._currents(field, resolution)
        self.figure = Figure(layout="constrained")
        self._build()

    def _currents(
        self, field: CurrentField, resolution: int
    ) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray, np.ndarray]:
        """Grid (km), speed |v| (F, R, R) and velocity (F, R, R, 2) [m/s] at the frame times."""
        x0, x1, y0, y1 = self.extent
        gx, gy = np.meshgrid(np.linspace(x0, x1, resolution), np.linspace(y0, y1, resolution))
        nodes = np.column_stack([gx.ravel(), gy.ravel()]) * 1e3
        vel = np.stack([field.velocity(float(t), nodes) for t in self.times])
        vel = vel.reshape(len(self.times), resolution, resolution, 2)
        return (gx, gy), np.hypot(vel[..., 0], vel[..., 1]), vel

    def _build(self) -> None:
        x0, x1, y0, y1 = self.extent
        n = len(self.trajs)
        width = float(np.clip(4.4 * (x1 - x0) / (y1 - y0), 2.5, 8.0))  # axes 4.4 in high
        fig = self.figure
        fig.set_size_inches((width + 0.5) * n + 1.3, 5.6)
        axes = np.atleast_1d(fig.subplots(1, n, sharex=True, sharey=True))
        gx, gy = self._grid
        step = max(1, gx.shape[0] // 12)
        self._quiver_at = (slice(None, None, step), slice(None, None, step))
        finite = np.isfinite(self._speed).any()
        vmax = (float(np.nanmax(self._speed)) if finite else 0.0) or 1.0  # > 0 for the norm
        # a few flat bands (light greys) compress far better in a GIF than a smooth ramp
        norm = BoundaryNorm(np.linspace(0.0, vmax, SPEED_LEVELS + 1), SPEED_LEVELS)
        cmap = ListedColormap(matplotlib.colormaps["Greys"](np.linspace(0.0, 0.55, SPEED_LEVELS)))
        self._panels: list[_Panel] = []
        for ax, key in zip(axes, self.trajs, strict=True):
            mesh = ax.pcolormesh(
                gx,
                gy,
                np.ma.masked_invalid(self._speed[0]),
                cmap=cmap,
                norm=norm,
                shading="auto",
            )
            q = self._quiver_at
            quiver = ax.quiver(
                gx[q],
                gy[q],
                *np.moveaxis(self._vel[0][q], -1, 0),
                color="0.45",
                width=0.003,
                scale=12 * vmax,
                scale_units="width",
            )
            trails = LineCollection([], colors="0.4", linewidths=0.5, alpha=0.4)
            links = tuple(
                LineCollection([], colors=s.color, linestyles=s.linestyle, linewidths=LINK_WIDTH,
                               gid=f"links|{state.name}")
                for state, s in LINK_STYLE.items()
            )  # fmt: skip
            ax.add_collection(trails)
            for collection in links:
                ax.add_collection(collection)
            dots = ax.scatter([], [], s=8, color=OKABE_ITO_NAMED["black"], zorder=4)
            rings = ax.scatter(
                [],
                [],
                s=70,
                facecolors="none",
                linewidths=1.5,
                edgecolors=LINK_STYLE[LinkState.COLLIDING].color,
                zorder=5,
                gid="rings",
            )
            ax.add_patch(
                Circle(
                    np.array(self.mission.target) / 1e3,
                    self.mission.target_radius / 1e3,
                    fill=False,
                    ls="--",
                    lw=1.5,
                    color=OKABE_ITO_NAMED["bluish green"],
                )
            )
            ax.set(xlim=(x0, x1), ylim=(y0, y1), xlabel="x [km]", aspect="equal")
            self._panels.append(_Panel(key, ax, mesh, quiver, trails, links, dots, rings))
        axes[0].set_ylabel("y [km]")
        fig.colorbar(
            self._panels[-1].speed,
            ax=list(axes),
            label="current speed [m/s]",
            fraction=0.03,
            ticks=norm.boundaries[::2],
            format="%.2f",
        )
        handles = [
            Line2D([], [], color=s.color, ls=s.linestyle, lw=LINK_WIDTH, label=s.label)
            for s in LINK_STYLE.values()
        ]
        handles[LinkState.COLLIDING].set(marker="o", ms=7, mfc="none", mew=1.5)  # the ring
        handles += [
            Line2D([], [], ls="", marker="o", color=OKABE_ITO_NAMED["black"], ms=4, label="vessel"),
            Line2D([], [], ls="--", color=OKABE_ITO_NAMED["bluish green"], label="target"),
        ]
        fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8)
        self.update(0)
        fig.draw_without_rendering()  # lay out once; the frames keep that layout (faster)
        fig.set_layout_engine("none")

    def update(self, k: int) -> list[Artist]:
        """Redraw the panels at frame ``k`` (time ``times[k]``); returns the changed artists."""
        t = float(self.times[k])
        changed: list[Artist] = []
        for p in self._panels:
            pos = self._positions[p.key]
            at = max(int(np.searchsorted(self.trajs[p.key].time.values, t, side="right")) - 1, 0)
            xy = pos[at]
            fl = link_states(xy * 1e3, self.params.r_com, self.params.r_coll)
            p.speed.set_array(np.ma.masked_invalid(self._speed[k]))
            p.quiver.set_UVC(*np.moveaxis(self._vel[k][self._quiver_at], -1, 0))
            p.trails.set_segments(list(np.swapaxes(pos[: at + 1], 0, 1)))
            for state, collection in zip(LinkState, p.links, strict=True):
                collection.set_segments(fl.segments[fl.state == state] / 1e3)
            p.dots.set_offsets(xy)
            hit = fl.state == LinkState.COLLIDING
            p.rings.set_offsets(xy[np.unique(np.concatenate([fl.i[hit], fl.j[hit]]))])
            counts = np.bincount(fl.state, minlength=len(LinkState))
            p.ax.set_title(
                f"{p.key}: {counts[0] + counts[1]} links, {counts[1]} near breaking, "
                f"{counts[2]} colliding",
                fontsize="medium",
            )
            changed += [p.speed, p.quiver, p.trails, *p.links, p.dots, p.rings, p.ax.title]
        self.figure.suptitle(f"t = {(t - self.mission.t0) / 3600.0:.1f} h")
        return changed


def ffmpeg_available() -> bool:
    """Whether matplotlib can write MP4 (an ffmpeg executable is on the path)."""
    return shutil.which("ffmpeg") is not None and writers.is_available("ffmpeg")


#: Colours every GIF frame holds exactly: the links', the vessels', the target's and white.
GIF_COLOURS: tuple[str, ...] = (
    *(s.color for s in LINK_STYLE.values()),
    OKABE_ITO_NAMED["black"],
    OKABE_ITO_NAMED["bluish green"],
    "#FFFFFF",
)


def _frame_callback(
    progress: Callable[[int, int], None] | None, done: int, total: int
) -> Callable[[int, int], None] | None:
    """Matplotlib's ``progress_callback(frame, n_frames)`` of one file, or None.

    It reports ``progress(done + frame + 1, total)`` over all files; None without ``progress``.
    """
    if progress is None:
        return None
    report = progress

    def callback(frame: int, _n_frames: int) -> None:
        report(done + frame + 1, total)

    return callback


def animate_missions(
    trajs: Mapping[str, xr.Dataset],
    field: CurrentField,
    path: str | Path,
    *,
    frames: int = 120,
    fps: int = 10,
    resolution: int = 80,
    dpi: int = 80,
    progress: Callable[[int, int], None] | None = None,
) -> list[Path]:
    """Write the animation of :class:`MissionFrames` to ``path`` (.gif, and .mp4 if ffmpeg).

    The GIF's frames share one palette that holds :data:`GIF_COLOURS` exactly
    (:class:`SharedPaletteGifWriter`).

    Parameters
    ----------
    trajs, field, frames, resolution
        As for :class:`MissionFrames`.
    path : path
        Output file; its suffix is replaced by .gif and .mp4 (directories are created).
    fps : int
        Frames per second of the files.
    dpi : int
        Pixels per inch of the frames.
    progress : callable, optional
        ``progress(done, total)`` after each frame written: ``done`` of ``total`` frames of
        all the files.

    Returns
    -------
    list of Path
        The files written: the GIF, then the MP4 where ffmpeg is available.
    """
    movie = MissionFrames(trajs, field, frames=frames, resolution=resolution)
    anim = FuncAnimation(movie.figure, movie.update, frames=len(movie.times), blit=False)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    targets: list[tuple[Path, AbstractMovieWriter]] = [
        (path.with_suffix(".gif"), SharedPaletteGifWriter(GIF_COLOURS, fps=fps))
    ]
    if ffmpeg_available():
        targets.append((path.with_suffix(".mp4"), FFMpegWriter(fps=fps)))
    total = len(movie.times) * len(targets)
    for n, (target, writer) in enumerate(targets):
        callback = _frame_callback(progress, n * len(movie.times), total)
        anim.save(target, writer=writer, dpi=dpi, progress_callback=callback)
    return [target for target, _ in targets]
