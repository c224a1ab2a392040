"""Numbered point labels that do not overprint, and the key that maps numbers to names.

Points that coincide on the plot share one label ("1,4,7", :func:`point_groups`,
:func:`coinciding_labels`); each label goes to the first of a ring of offsets around its
point whose box overlaps no label, legend or marker already placed, and a label pushed away
from its point gets a leader line (:func:`label_points`). :func:`add_point_key` writes the
key beside the axes.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.text import Annotation, Text
from matplotlib.transforms import Bbox
from numpy.typing import ArrayLike

__all__ = ["add_point_key", "coinciding_labels", "figure_of", "label_points", "point_groups"]


def point_groups(
    x: ArrayLike,
    y: ArrayLike,
    xlim: tuple[float, float],
    ylim: tuple[float, float],
    tol: float = 0.012,
) -> list[list[int]]:
    """Indices of points that coincide on a plot, in groups (NaN points left out).

    In axes units u = (x - xlim[0]) / (xlim[1] - xlim[0]) (and v likewise for y), point j
    joins the first group whose first point i has |u_j - u_i| <= ``tol`` and
    |v_j - v_i| <= ``tol``; otherwise it starts a group. Groups and their members are in
    the order of the points.
    """
    u = (np.asarray(x, float) - xlim[0]) / (xlim[1] - xlim[0])
    v = (np.asarray(y, float) - ylim[0]) / (ylim[1] - ylim[0])
    groups: list[list[int]] = []
    for j in np.flatnonzero(np.isfinite(u) & np.isfinite(v)):
        for g in groups:
            if abs(u[j] - u[g[0]]) <= tol and abs(v[j] - v[g[0]]) <= tol:
                g.append(int(j))
                break
        else:
            groups.append([int(j)])
    return groups


def _group_text(numbers: Sequence[int], group: Sequence[int]) -> str:
    """Label of a group of points: its distinct numbers in order, "1,4,7"."""
    return ",".join(str(k) for k in dict.fromkeys(numbers[i] for i in group))


def coinciding_labels(
    x: ArrayLike,
    y: ArrayLike,
    numbers: Sequence[int],
    xlim: tuple[float, float],
    ylim: tuple[float, float],
    tol: float = 0.012,
) -> list[str]:
    """The labels :func:`label_points` gives groups of coinciding points, e.g. ``["3,6"]``.

    Those of the groups (of :func:`point_groups`) that hold several distinct numbers.
    """
    numbers = list(numbers)
    texts = [_group_text(numbers, g) for g in point_groups(x, y, xlim, ylim, tol)]
    return [t for t in texts if "," in t]


def _offsets(w: float, h: float, levels: int) -> Iterator[tuple[float, float]]:
    """Candidate offsets [pt] of a w x h label's lower-left corner from its point.

    The four corners around the point, then stacked up and down by one label height at a time
    (``levels`` of each; without bound for levels < 0).
    """
    gap = 3.0
    yield from ((gap, gap), (gap, -gap - h), (-gap - w, gap), (-gap - w, -gap - h))
    k = 1
    while levels < 0 or k <= levels:
        yield gap, gap + k * (h + 1.0)
        yield gap, -gap - h - k * (h + 1.0)
        k += 1


def figure_of(artist: Artist) -> Figure:
    """The figure an artist is drawn on (a TypeError if it is on none, or on a subfigure)."""
    fig = artist.get_figure()
    if not isinstance(fig, Figure):
        raise TypeError(f"{artist!r} is not drawn on a Figure")
    return fig


def _place(ann: Annotation, placed: Sequence[Bbox], avoid: Sequence[Bbox], frame: Bbox) -> bool:
    """Move ``ann`` to the first free offset of :func:`_offsets`; True if beyond the four corners.

    Free: its box (padded by 1 pt) overlaps none of ``placed`` [display units], the best ranked
    among the first levels: inside ``frame`` and off every box of ``avoid`` first, then one of the
    two, then neither. Returns True if the label went beyond the four corners next to its point.
    """
    pt = figure_of(ann).dpi / 72.0
    size = ann.get_window_extent()
    w, h = size.width / pt, size.height / pt

    def box_at(off: tuple[float, float]) -> Bbox:
        ann.xyann = off
        return ann.get_window_extent().padded(pt)

    def free(box: Bbox) -> bool:
        return not any(box.overlaps(p) for p in placed)

    best: tuple[int, tuple[float, float]] | None = None
    for off in _offsets(w, h, 12):
        box = box_at(off)
        if not free(box):
            continue
        inside = frame.contains(box.x0, box.y0) and frame.contains(box.x1, box.y1)
        rank = int(inside) + int(not any(box.overlaps(m) for m in avoid))
        if best is None or rank > best[0]:
            best = (rank, off)
        if rank == 2:
            break
    off = best[1] if best is not None else next(o for o in _offsets(w, h, -1) if free(box_at(o)))
    ann.xyann = off
    return off not in list(_offsets(w, h, 0))


def label_points(
    ax: Axes,
    x: ArrayLike,
    y: ArrayLike,
    numbers: Sequence[int],
    *,
    tol: float = 0.012,
    fontsize: float = 7.0,
) -> list[Annotation]:
    """Label the points (x_i, y_i) of ``ax`` with their ``numbers``, without overprinting.

    Coinciding points (:func:`point_groups` with ``tol`` on the current limits) get one
    label listing their distinct numbers, "1,4,7". Labels are placed one group at a time,
    in order of the groups, at the first candidate offset of ``_offsets`` whose text box
    (padded by 1 pt, in display coordinates after the figure's layout) overlaps no earlier
    label nor legend of ``ax``, preferring offsets that stay inside the axes and off the
    other points' markers; a label placed farther than next to its point has a leader line.
    Labels are left out of the layout (it would move them); call this after every other
    artist of the figure exists, with the axes limits final.

    Returns the labels (Annotations with gid ``"point-label"``), in group order.
    """
    fig = figure_of(ax)
    numbers = list(numbers)
    groups = point_groups(x, y, ax.get_xlim(), ax.get_ylim(), tol)
    fig.draw_without_rendering()
    xy = np.column_stack([np.asarray(x, float), np.asarray(y, float)])
    disp = ax.transData.transform(xy)
    pt = fig.dpi / 72.0  # display units per point
    frame = ax.get_window_extent()
    corners = [disp[g[0]] - 4 * pt for g in groups]
    markers = [Bbox.from_bounds(x0, y0, 8 * pt, 8 * pt) for x0, y0 in corners]
    legends = [a.get_window_extent() for a in ax.get_children() if isinstance(a, Legend)]
    labels: list[Annotation] = []
    for n, g in enumerate(groups):
        style: dict[str, Any] = {"textcoords": "offset points", "fontsize": fontsize,
                                 "gid": "point-label", "annotation_clip": False}  # fmt: skip
        ann = ax.annotate(_group_text(numbers, g), tuple(xy[g[0]]), xytext=(0, 0), **style)
        ann.set_in_layout(False)
        placed = [*legends, *(a.get_window_extent().padded(pt) for a in labels)]
        if _place(ann, placed, markers[:n] + markers[n + 1 :], frame):
            # a label away from its point gets a leader line to it (same text box)
            leader = {"arrowstyle": "-", "lw": 0.5, "color": "0.45", "shrinkA": 0, "shrinkB": 3}
            ann.remove()
            ann = ax.annotate(ann.get_text(), ann.xy, xytext=ann.xyann, arrowprops=leader, **style)
            ann.set_in_layout(False)
        labels.append(ann)
    return labels


def add_point_key(
    ax: Axes, entries: Sequence[str], title: str, *, coinciding: Sequence[str] = ()
) -> Text:
    """A key right of ``ax`` mapping point numbers to descriptions (gid ``"point-key"``).

    Line i + 1 reads "i+1: entries[i]" under ``title``; each label of ``coinciding``
    (:func:`coinciding_labels`) adds a line "3,6: 2 points at one place". The key is part
    of the layout, so that :func:`label_points` (called after it) sees the final axes.
    """
    lines = [title, *(f"{i}: {e}" for i, e in enumerate(entries, start=1))]
    lines += [f"{t}: {t.count(',') + 1} points at one place" for t in dict.fromkeys(coinciding)]
    return ax.annotate(
        "\n".join(lines), (1.03, 1.0), xycoords="axes fraction", va="top", ha="left",
        fontsize=7, gid="point-key",
        bbox={"boxstyle": "round,pad=0.4", "fc": "white", "ec": "0.6", "lw": 0.6},
    )  # fmt: skip
