"""Mission maps and numbered point labels of :mod:`safeswarm.viz`, read back from
the drawn Axes."""

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.contour import ContourSet
from matplotlib.figure import Figure
from matplotlib.text import Text

from safeswarm.geo import LocalFrame
from safeswarm.missions import Mission
from safeswarm.viz import (
    add_point_key,
    coinciding_labels,
    label_points,
    plot_missions,
    point_groups,
)
from safeswarm.viz.style import OKABE_ITO


def _fleet(frame, x0, target):
    starts = np.array([[x0, 0.0], [x0 + 4000.0, 0.0], [x0, 4000.0]])
    return Mission(t0=0.0, starts=starts, target=target, target_radius=10_000.0, frame=frame)


def test_missions_map_has_coast_links_legend_and_its_projection():
    frame = LocalFrame(-89.5, 29.0)
    missions = [_fleet(frame, 0.0, (30_000.0, -20_000.0)), _fleet(frame, -40_000.0, (0.0, 0.0))]
    extent = (-91.0, -88.0, 28.0, 30.5)  # the Mississippi delta: land and sea
    ax = plot_missions(missions, extent=extent, resolution=0.1).axes[0]
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend[:3] == ["fleet starts", "target disk", "fleet-to-target link"]
    links = [ln for ln in ax.get_lines() if ln.get_gid() == "fleet-target-link"]
    assert len(links) == len(missions)
    for link, m in zip(links, missions, strict=True):
        centre = m.starts.mean(axis=0)
        np.testing.assert_allclose(
            link.get_xydata(),
            np.column_stack(m.frame.to_lonlat(*np.column_stack([centre, m.target]))),
        )
    # a coastline: the 0.5 contour of the land mask, with at least one segment
    (coast,) = [c for c in ax.collections if isinstance(c, ContourSet)]
    assert coast.levels.tolist() == [0.5] and len(coast.allsegs[0]) > 0
    # equirectangular with the standard parallel at the mean latitude, said in the title
    phi0 = np.mean(extent[2:])
    assert ax.get_aspect() == pytest.approx(1.0 / np.cos(np.deg2rad(phi0)))
    assert (
        "equirectangular" in ax.get_title() and f"standard parallel {phi0:.1f}°N" in ax.get_title()
    )
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("longitude [°E]", "latitude [°N]")


def test_missions_map_needs_frames():
    with pytest.raises(ValueError, match="no geographic frame"):
        plot_missions([_fleet(None, 0.0, (1.0, 1.0))], extent=(-90.0, -89.0, 25.0, 26.0))


def test_point_groups_join_points_within_the_tolerance_of_a_groups_first():
    x = [0.0, 0.005, 0.5, 0.011, 0.02, np.nan]
    y = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]
    groups = point_groups(x, y, (0.0, 1.0), (0.0, 1.0), tol=0.012)
    # 0.02 is within tol of 0.011 but not of the group's first point 0.0
    assert groups == [[0, 1, 3], [2], [4]]
    assert coinciding_labels(x, y, [1, 2, 3, 4, 5, 6], (0.0, 1.0), (0.0, 1.0)) == ["1,2,4"]
    # one number twice is no coincidence worth a note
    assert coinciding_labels([1.0, 1.0], [1.0, 1.0], [3, 3], (0.0, 2.0), (0.0, 2.0)) == []


@pytest.mark.parametrize("seed", range(3))
def test_labels_of_crowded_points_do_not_overlap(seed):
    rng = np.random.default_rng(seed)
    # 30 points, half of them on the x axis, some exactly on top of each other
    x = np.round(rng.uniform(0, 10, 30), 1)
    y = np.where(rng.random(30) < 0.5, 0.0, np.round(rng.uniform(0, 1, 30), 1))
    x[5:8], y[5:8] = x[4], y[4]
    fig = Figure(figsize=(7, 5), layout="constrained")
    ax = fig.subplots()
    ax.scatter(x, y, clip_on=False, color=OKABE_ITO[0])
    ax.set(xlim=(0, 10), ylim=(0, 1), xlabel="x [km]", ylabel="rate [-]")
    ax.legend(["points"], loc="upper right")
    numbers = list(range(1, 31))
    together = coinciding_labels(x, y, numbers, ax.get_xlim(), ax.get_ylim())
    add_point_key(ax, [f"p{i}" for i in numbers], "points", coinciding=together)
    labels = label_points(ax, x, y, numbers)
    FigureCanvasAgg(fig).draw()
    texts = [t.get_text() for t in labels]
    assert "5,6,7,8" in texts
    assert sorted(int(k) for t in texts for k in t.split(",")) == numbers
    # the label texts (not their leader lines) and the legend
    boxes = [Text.get_window_extent(t) for t in labels] + [ax.get_legend().get_window_extent()]
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert not a.overlaps(b)
    (key,) = [t for t in ax.texts if t.get_gid() == "point-key"]
    assert "5,6,7,8: 4 points at one place" in key.get_text().splitlines()
