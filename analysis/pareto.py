"""Pareto fronts of a parameter sweep: the non-dominated grid points and their figure.

A sweep table (:func:`safeswarm.experiment.sweep.sweep`) has one row per setting and grid
point. With two objectives x and y, both minimised, a point p is dominated if some q has
q_x <= p_x and q_y <= p_y with at least one strict; :func:`pareto_front` keeps the points no
other point dominates and :func:`plot_pareto` draws every point and the front, with the 95 %
intervals of the tables (:func:`sweep_intervals`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from safeswarm.analysis.stats import cell_interval
from safeswarm.experiment.sweep import RESERVED, SWEEP_METRICS, value_text
from safeswarm.viz import add_point_key, coinciding_labels, label_points
from safeswarm.viz.style import OKABE_ITO

__all__ = ["pareto_front", "plot_pareto", "sweep_intervals"]


def _front_mask(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Non-dominated points of (x, y), both minimised; NaN points are never on the front.

    p is dominated iff some q has q_x <= p_x, q_y <= p_y and (q_x < p_x or q_y < p_y).
    Sorted by x, a point is on the front iff its y is the least of its x-tie group and
    strictly below every y of smaller x. Equal points are both kept. O(n log n).
    """
    keep = np.zeros(x.size, dtype=bool)
    ok = np.flatnonzero(~(np.isnan(x) | np.isnan(y)))
    order = ok[np.lexsort((y[ok], x[ok]))]
    best = math.inf  # least y over strictly smaller x
    start = 0
    while start < order.size:
        stop = start
        while stop < order.size and x[order[stop]] == x[order[start]]:
            stop += 1
        group = order[start:stop]
        y_min = y[group[0]]  # sorted by y within the group
        if y_min < best:
            keep[group[y[group] == y_min]] = True
            best = y_min
        start = stop
    return keep


def pareto_front(
    df: pd.DataFrame, x: str = "dmin_target_km_mean", y: str = "disconnection_rate"
) -> pd.DataFrame:
    """The rows of ``df`` that no other row of the same setting dominates (x, y minimised).

    A row p is dominated by q if q[x] <= p[x] and q[y] <= p[y] with at least one strict;
    equal rows do not dominate each other (both stay), rows with NaN in x or y are left
    out. Per ``setting`` when the column exists. Returns the front rows (original index)
    sorted by setting (order of appearance), then x, then y.
    """
    if df.empty:
        return df.copy()
    groups = df.groupby("setting", sort=False) if "setting" in df else [(None, df)]
    parts = []
    for _, block in groups:
        xs = block[x].to_numpy(dtype=float)
        ys = block[y].to_numpy(dtype=float)
        front = block[_front_mask(xs, ys)]
        order = np.lexsort((front[y].to_numpy(float), front[x].to_numpy(float)))
        parts.append(front.iloc[order])
    return pd.concat(parts)


def _param_columns(df: pd.DataFrame, params: Sequence[str] | None) -> list[str]:
    if params is not None:
        return list(params)
    if "params" in df.attrs:
        return list(df.attrs["params"])
    return [c for c in df.columns if c not in RESERVED]


def _axis_label(column: str) -> str:
    """Axis label of a sweep column.

    The registry's summary label of a metric column, a rate "[fraction of missions]"; other columns
    by name.
    """
    if column not in SWEEP_METRICS:
        return column
    metric = SWEEP_METRICS[column]
    unit = " [fraction of missions]" if metric.kind == "indicator" else ""
    return metric.axis_label(summary=True) + unit


def sweep_intervals(df: pd.DataFrame, column: str) -> tuple[np.ndarray, np.ndarray] | None:
    """95 % intervals (low, high) of the values of a sweep column, as the tables compute them.

    Each row is read as a summary cell of n = ``n_runs`` - ``n_errors`` successful missions
    and given :func:`~safeswarm.analysis.stats.cell_interval`: for a rate (an indicator metric)
    the Wilson interval of round(rate n) events in n, for a tested mean the mean
    ± t(0.975, n - 1) x its standard error (the column of
    :data:`~safeswarm.experiment.sweep.SWEEP_SEMS`); NaN where undefined (n = 0, or n < 2 for
    a mean). None when the table cannot give them: ``column`` is no sweep metric, the table
    has no ``n_runs``, or the metric is a mean without a standard error in the table (an
    untested metric, or a table written before sweeps had them).
    """
    metric = SWEEP_METRICS.get(column)
    if metric is None or "n_runs" not in df:
        return None
    cells = pd.DataFrame({
        "n_missions": df["n_runs"] - (df["n_errors"] if "n_errors" in df else 0),
        metric.summary_column: df[column],
    })  # fmt: skip
    if metric.kind != "indicator":
        if metric.test is None or metric.sem_column not in df:
            return None
        cells[metric.sem_column] = df[metric.sem_column]
    bounds = np.array([cell_interval(row, metric) for _, row in cells.iterrows()], float)
    return bounds[:, 0], bounds[:, 1]


def _interval_text(column: str) -> str:
    """How :func:`sweep_intervals` makes the intervals of ``column``: "Wilson" or "t SEM"."""
    return "Wilson" if SWEEP_METRICS[column].kind == "indicator" else "mean ± t SEM"


def _rate_axis(ax: Axes, values: np.ndarray, upper: np.ndarray) -> None:
    """Y limits of a rate (fraction in [0, 1]): from 0 to 15 % above the largest value.

    The largest of ``values`` and of the intervals' ``upper`` bounds; at least 0.1 and at most
    1.02. "all rates 0" in the middle when every value is 0.
    """
    finite = values[np.isfinite(values)]
    tops = np.concatenate([finite, upper[np.isfinite(upper)]])
    top = float(tops.max()) if tops.size else 0.0
    ax.set_ylim(0.0, min(1.02, max(0.1, 1.15 * top)))
    if finite.size and not finite.any():
        ax.text(0.5, 0.5, "all rates 0", transform=ax.transAxes, ha="center", va="center",
                color="0.3", gid="all-zero")  # fmt: skip


def plot_pareto(
    df: pd.DataFrame,
    x: str = "dmin_target_km_mean",
    y: str = "disconnection_rate",
    params: Sequence[str] | None = None,
) -> Figure:
    """All points of a sweep and their Pareto front, one panel per setting.

    Every point is drawn (scatter, gid ``"grid points"``) and numbered 1, 2, ... by grid
    point (its ``filter`` label, else its parameter values, in order of appearance; the
    same number in every panel), coinciding points sharing one label "1,4,7"
    (:func:`~safeswarm.viz.label_points`); a key right of the last panel maps the
    numbers to the parameters ("kappa=2, rho=1"). The front of :func:`pareto_front` is a
    step line (drawstyle "steps-post", label "Pareto front") through its points in order
    of x: the boundary of the region the front dominates. Every point has the 95 % intervals
    of :func:`sweep_intervals` on each axis that has them (error bars, gid ``"intervals"``,
    whose legend entry says how each axis's were made: "Wilson" for a rate, "mean ± t SEM"
    for a mean), none where the table cannot give them. A rate axis (an indicator metric's)
    starts at 0 and holds the intervals. ``params`` names the parameter columns (default
    ``df.attrs["params"]``, else every column that is not a key or metric).
    """
    names = _param_columns(df, params)
    blocks = list(df.groupby("setting", sort=False)) if "setting" in df else [("", df)]
    described = [", ".join(f"{n}={value_text(row[n])}" for n in names) for _, row in df.iterrows()]
    keys = list(df["filter"]) if "filter" in df else described
    points = list(dict.fromkeys(keys))
    number = pd.Series([points.index(k) + 1 for k in keys], index=df.index)
    key_text = [described[keys.index(k)] for k in points]
    fig = Figure(figsize=(4.6 * len(blocks) + 2.0, 4.4), layout="constrained")
    axes = fig.subplots(1, len(blocks), squeeze=False)[0]
    for ax, (setting, block) in zip(axes, blocks, strict=True):
        front = pareto_front(block, x, y)
        ax.scatter(block[x], block[y], s=24, color="0.55", zorder=2, label="grid points",
                   gid="grid points", clip_on=False)  # fmt: skip
        ax.step(front[x], front[y], where="post", color=OKABE_ITO[3], marker="o", ms=5,
                zorder=3, label="Pareto front", clip_on=False)  # fmt: skip
        xi, yi = sweep_intervals(block, x), sweep_intervals(block, y)
        if xi is not None or yi is not None:
            _draw_intervals(ax, block[x].to_numpy(float), block[y].to_numpy(float), xi, yi,
                            [_interval_text(c) if i is not None else "none in the table"
                             for c, i in ((x, xi), (y, yi))])  # fmt: skip
        metric = SWEEP_METRICS.get(y)
        if metric is not None and metric.kind == "indicator":
            values = block[y].to_numpy(float)
            _rate_axis(ax, values, yi[1] if yi is not None else values)
        ax.set_xlabel(_axis_label(x))
        ax.set_ylabel(_axis_label(y))
        n_runs = f", {int(block['n_runs'].max())} missions" if "n_runs" in block else ""
        ax.set_title((str(setting).upper() if setting else "sweep") + n_runs)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    together = [
        label
        for ax, (_, b) in zip(axes, blocks, strict=True)
        for label in coinciding_labels(b[x], b[y], number[b.index], ax.get_xlim(), ax.get_ylim())
    ]
    add_point_key(axes[-1], key_text, "grid points", coinciding=together)
    fig.suptitle(f"parameter sweep over {', '.join(names)}: both objectives minimised")
    for ax, (_, block) in zip(axes, blocks, strict=True):
        label_points(
            ax, block[x].to_numpy(float), block[y].to_numpy(float), number[block.index].to_list()
        )
    return fig


def _draw_intervals(
    ax: Axes,
    x: np.ndarray,
    y: np.ndarray,
    xi: tuple[np.ndarray, np.ndarray] | None,
    yi: tuple[np.ndarray, np.ndarray] | None,
    how: Sequence[str],
) -> None:
    """Error bars from the points (x, y) to the interval bounds ``xi``, ``yi`` (None: no bars).

    Grey, under the points, gid ``"intervals"``; the legend entry reads "95 % intervals (x: how[0];
    y: how[1])".
    """

    def err(values: np.ndarray, bounds: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray | None:
        return None if bounds is None else np.vstack([values - bounds[0], bounds[1] - values])

    bars = ax.errorbar(x, y, xerr=err(x, xi), yerr=err(y, yi), fmt="none", ecolor="0.55",
                       elinewidth=0.8, capsize=2, zorder=1,
                       label=f"95 % intervals (x: {how[0]}; y: {how[1]})")  # fmt: skip
    for artist in bars.get_children():
        artist.set_gid("intervals")
