"""Figures: single missions, their animation, the energy check, and the shared style.

- :mod:`safeswarm.viz.missions`: trajectories over the currents, missions on a map;
- :mod:`safeswarm.viz.animation`: a mission as a GIF/MP4 (:func:`animate_missions`);
- :mod:`safeswarm.viz.energy`: the energy check of one mission (:func:`plot_energy`);
- :mod:`safeswarm.viz.labels`: numbered point labels that do not overprint;
- :mod:`safeswarm.viz.style`: the palette and colormaps (import them from there) and
  :func:`save_figure`.

Every function returns a matplotlib Figure built with the object-oriented API (no pyplot, no
global backend state). Evaluation and the safety layers never import this package.
"""

from safeswarm.viz.energy import plot_energy
from safeswarm.viz.labels import add_point_key, coinciding_labels, label_points, point_groups
from safeswarm.viz.missions import (
    TrajectoryArtists,
    add_trajectory_colorbars,
    draw_trajectories,
    mission_legend_handles,
    plot_missions,
    plot_trajectories,
    trajectory_extent,
    trajectory_legend_handles,
)
from safeswarm.viz.style import save_figure

__all__ = [
    "TrajectoryArtists",
    "add_point_key",
    "add_trajectory_colorbars",
    "coinciding_labels",
    "draw_trajectories",
    "label_points",
    "mission_legend_handles",
    "plot_energy",
    "plot_missions",
    "plot_trajectories",
    "point_groups",
    "save_figure",
    "trajectory_extent",
    "trajectory_legend_handles",
]
