"""Parameter sweeps of one safety filter and their Pareto fronts.

:func:`sweep` runs one study whose filters are the points of a grid of one filter's
parameters, e.g. LISIC's kappa x rho or the CBF margins. All points are filters of the same
study, so they run on the same missions behind the same HJ tubes (one solve per mission and
setting, shared by every point). It returns one row per (setting, grid point) with the
parameters as columns. :func:`pareto_front` keeps the points no other point dominates and
:func:`plot_pareto` draws them.

A grid parameter is passed to the filter's constructor, unless it is a field of
:class:`~safeswarm.config.SwarmParams` (``kappa``, ``rho``, ``epsilon``, ...): those are set
in the copy of the study's fleet parameters that the filter receives. The simulator, the
planner and the metrics keep the study's own parameters.

    safeswarm sweep RUN_OUT --filter lisic --param kappa=1,2,4 --param rho=0,1,3 \\
        [--world double-gyre] [--n-missions N] [--hours H] [--settings hc-hc,fc-hc] \\
        [--workers N]

(or ``python -m analysis.sweep ...``) writes the run directory RUN_OUT (resumable),
``RUN_OUT/sweep.csv`` and ``RUN_OUT/pareto.png`` and prints the table and the fronts.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import re
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from safeswarm.config import SwarmParams
from safeswarm.experiment import (
    FILTERS,
    Executor,
    FilterSpec,
    StudyError,
    StudySpec,
    WorldSpec,
    load_spec,
    run_study,
    summary,
)
from safeswarm.filters import SafetyFilter, build, takes_params
from safeswarm.metrics import METRICS as REGISTRY
from safeswarm.metrics import Metric
from safeswarm.plotting import (
    OKABE_ITO,
    add_point_key,
    coinciding_labels,
    label_points,
    save_figure,
)

__all__ = [
    "SweptFilter",
    "add_arguments",
    "grid_filters",
    "pareto_front",
    "plot_pareto",
    "run_command",
    "sweep",
]

#: Fields of SwarmParams; a grid parameter of this name goes into the filter's params.
SWARM_FIELDS: frozenset[str] = frozenset(f.name for f in dataclasses.fields(SwarmParams))

#: Names that sweep tables have always had for two summary columns.
_SWEEP_NAMES = {
    "reached_fraction_mean": "reached_rate",
    "filter_ms_per_step_mean": "filter_ms_per_step",
}

#: Metric columns of :func:`sweep` -> registry metric; a column holds the metric's
#: :func:`~safeswarm.experiment.table.summary` value (its summary column, by the same name
#: except the two of ``_SWEEP_NAMES``).
METRICS: MappingProxyType[str, Metric] = MappingProxyType(
    {
        _SWEEP_NAMES.get(m.summary_column, m.summary_column): m
        for m in (
            REGISTRY[c]
            for c in (
                "disconnection",
                "collision",
                "dmin_target",
                "ipm",
                "lambda2_min",
                "reached_fraction",
                "mean_interference",
                "filter_ms_per_step",
            )
        )
    }
)
_RESERVED = {"setting", "filter", "n_runs", "n_errors", *METRICS}
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


@dataclasses.dataclass(frozen=True)
class SweptFilter:
    """Filter factory for a study registry: ``SweptFilter(cls)(params, **kwargs)``.

    Keyword arguments named like a :class:`SwarmParams` field replace that field of
    ``params`` (``dataclasses.replace``); the others go to ``cls``. ``cls`` receives
    ``params`` only if its constructor takes it. Picklable (worker processes rebuild it).
    """

    cls: type[SafetyFilter]

    def __call__(self, params: SwarmParams, **kwargs: Any) -> SafetyFilter:
        swarm = {k: kwargs.pop(k) for k in list(kwargs) if k in SWARM_FIELDS}
        if swarm and not takes_params(self.cls):
            raise TypeError(f"{self.cls.__name__} takes no params; cannot set {sorted(swarm)}")
        return build(self.cls, dataclasses.replace(params, **swarm), **kwargs)


def _scalar(value: Any, where: str) -> Any:
    """A grid value as a plain Python scalar (it is stored in the spec's JSON)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{where}: values must be finite, got {value!r}")
    if not isinstance(value, bool | int | float | str):
        raise ValueError(f"{where}: values must be numbers or strings, got {value!r}")
    return value


def _text(value: Any) -> str:
    """Short exact text of a grid value: "%g" when it reads back equal, else repr."""
    if isinstance(value, float):
        short = f"{value:g}"
        return short if float(short) == value else repr(value)
    return str(value)


def _check_grid(grid: Mapping[str, Sequence[Any]]) -> dict[str, list[Any]]:
    if not grid:
        raise ValueError("grid: give at least one parameter")
    axes: dict[str, list[Any]] = {}
    for name, values in grid.items():
        if not _NAME.fullmatch(name) or name in _RESERVED or name in ("name", "label"):
            raise ValueError(f"grid: invalid or reserved parameter name {name!r}")
        if isinstance(values, str) or len(values) == 0:
            raise ValueError(f"grid[{name!r}]: give a non-empty sequence of values")
        vals = [_scalar(v, f"grid[{name!r}]") for v in values]
        if len({_text(v) for v in vals}) != len(vals):
            raise ValueError(f"grid[{name!r}]: repeated values {vals}")
        axes[name] = vals
    return axes


def grid_filters(
    filter_name: str, grid: Mapping[str, Sequence[Any]], fixed: Mapping[str, Any] | None = None
) -> tuple[FilterSpec, ...]:
    """One :class:`FilterSpec` per point of the grid (Cartesian product, first axis slowest).

    Every spec has the name ``filter_name``, the point's parameters (over ``fixed``) and a
    label naming them, e.g. ``lisic_kappa2_rho0.5`` (a study's filters need distinct
    labels: a FilterSpec's key is its label, else its name).
    """
    axes = _check_grid(grid)
    fixed = {k: v for k, v in (fixed or {}).items() if k not in axes}
    specs = []
    for point in itertools.product(*axes.values()):
        params = dict(zip(axes, point, strict=True))
        label = "_".join([filter_name, *(f"{k}{_text(v)}" for k, v in params.items())])
        items = tuple(sorted({**fixed, **params}.items()))
        specs.append(FilterSpec(filter_name, items, label))
    return tuple(specs)


def sweep(
    base: StudySpec,
    filter_name: str,
    grid: Mapping[str, Sequence[Any]],
    out: str | Path,
    executor: Executor | None = None,
    *,
    filters: Mapping[str, type[SafetyFilter]] = FILTERS,
    progress: bool = True,
) -> pd.DataFrame:
    """Run ``filter_name`` at every point of ``grid`` on the missions of ``base``.

    Parameters
    ----------
    base : StudySpec
        World, missions, settings, fleet, simulator and planner of the sweep. Its filters
        are replaced by the grid points; parameters of a filter named ``filter_name`` in it
        that the grid does not set are kept for every point.
    filter_name : str
        Registry name of the filter (e.g. "lisic", "cbf").
    grid : mapping
        Parameter name -> values; every combination is run.
    out : path
        Run directory (resumable, see :func:`safeswarm.experiment.run_study`).
    executor : Executor, optional
        Where missions run (default: serial).
    filters : mapping, optional
        Filter registry (default :data:`safeswarm.experiment.FILTERS`).
    progress : bool
        Progress bar on stderr.

    Returns
    -------
    pandas.DataFrame
        One row per (setting, grid point), in study order: ``setting``, ``filter`` (the
        point's label), one column per grid parameter, ``n_runs`` (all runs), ``n_errors``
        (runs that raised), then over the runs without error: ``disconnection_rate`` and
        ``collision_rate`` (fractions of missions), the means ``dmin_target_km_mean`` [km],
        ``ipm_mean`` [vessels], ``lambda2_min_mean`` [-], ``reached_rate``,
        ``interference_mean``, ``filter_ms_per_step``. ``attrs["params"]`` lists the
        parameter columns.

    Raises
    ------
    ValueError
        A bad grid (empty, repeated values, reserved names).
    StudyError
        Unknown filter, parameters it does not take, or what :func:`run_study` refuses.
    """
    if filter_name not in filters:
        raise StudyError(f"unknown filter {filter_name!r}; known: {sorted(filters)}")
    fixed = next((f.kwargs for f in base.filters if f.name == filter_name), {})
    points = grid_filters(filter_name, grid, fixed)
    spec = dataclasses.replace(base, filters=points)
    registry = {**filters, filter_name: SweptFilter(filters[filter_name])}
    results = run_study(spec, out, executor=executor, filters=registry, progress=progress)
    return sweep_table(results, points, list(grid))


def sweep_table(
    results: pd.DataFrame, points: Sequence[FilterSpec], names: Sequence[str]
) -> pd.DataFrame:
    """Rows of :func:`sweep` from a study's results and its grid-point filter specs."""
    by_key = {p.key: p.kwargs for p in points}
    rows = []
    for _, row in summary(results).iterrows():
        key = row["filter"]
        if key not in by_key:
            continue
        entry: dict[str, Any] = {"setting": row["setting"], "filter": key}
        entry.update({n: by_key[key][n] for n in names})
        entry["n_runs"] = int(row["n_missions"] + row["n_failed"])
        entry["n_errors"] = int(row["n_failed"])
        entry.update({name: float(row[m.summary_column]) for name, m in METRICS.items()})
        rows.append(entry)
    df = pd.DataFrame(rows)
    df.attrs["params"] = list(names)
    return df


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
    return [c for c in df.columns if c not in _RESERVED]


def _axis_label(column: str) -> str:
    """Axis label of a sweep column: the registry's summary label of a metric column, a
    rate "[fraction of missions]"; other columns by name."""
    if column not in METRICS:
        return column
    metric = METRICS[column]
    unit = " [fraction of missions]" if metric.kind == "indicator" else ""
    return metric.axis_label(summary=True) + unit


def _rate_axis(ax: Axes, values: np.ndarray) -> None:
    """y limits of a rate (fraction in [0, 1]): from 0 to 15 % above the largest value,
    at least 0.1 and at most 1.02; "all rates 0" in the middle when every value is 0."""
    finite = values[np.isfinite(values)]
    top = float(finite.max()) if finite.size else 0.0
    ax.set_ylim(0.0, min(1.02, max(0.1, 1.15 * top)))
    if finite.size and top == 0.0:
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
    (:func:`~safeswarm.plotting.label_points`); a key right of the last panel maps the
    numbers to the parameters ("kappa=2, rho=1"). The front of :func:`pareto_front` is a
    step line (drawstyle "steps-post", label "Pareto front") through its points in order
    of x: the boundary of the region the front dominates. A rate axis (an indicator
    metric's) starts at 0. ``params`` names the parameter columns (default
    ``df.attrs["params"]``, else every column that is not a key or metric).
    """
    names = _param_columns(df, params)
    blocks = list(df.groupby("setting", sort=False)) if "setting" in df else [("", df)]
    described = [", ".join(f"{n}={_text(row[n])}" for n in names) for _, row in df.iterrows()]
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
        metric = METRICS.get(y)
        if metric is not None and metric.kind == "indicator":
            _rate_axis(ax, block[y].to_numpy(float))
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


# ---- command line ---------------------------------------------------------------------------
# The sweep command, ``safeswarm sweep`` and ``python -m analysis.sweep``: safeswarm.cli builds
# both from add_arguments and run_command, adds the executor options and reports errors.
def _parse_value(text: str) -> Any:
    text = text.strip()
    if re.fullmatch(r"[+-]?\d+", text):
        return int(text)
    try:
        return float(text)
    except ValueError:
        pass
    return {"true": True, "false": False}.get(text.lower(), text)


def _parse_param(text: str) -> tuple[str, list[Any]]:
    """``NAME=v1,v2,...`` -> (name, values), checked as a grid axis."""
    name, sep, values = text.partition("=")
    if not sep or not name.strip() or not values.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=v1,v2,..., got {text!r}")
    axis = [_parse_value(v) for v in values.split(",") if v.strip()]
    try:
        _check_grid({name.strip(): axis})
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from err
    return name.strip(), axis


class _GridAxis(argparse.Action):
    """``--param NAME=V1,V2``: one axis more of the grid (a dict name -> values)."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        name, axis = values
        grid = dict(getattr(namespace, self.dest) or {})
        if name in grid:
            raise argparse.ArgumentError(self, f"{name!r} is given twice")
        setattr(namespace, self.dest, {**grid, name: axis})


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the sweep command's own options to ``parser`` (how it executes, ``--workers`` and
    ``--dask``, is added by :mod:`safeswarm.cli`)."""
    add = parser.add_argument
    add("out", help="run directory (resumable); sweep.csv and pareto.png are written there")
    add("--filter", required=True, help=f"filter to sweep, one of {','.join(FILTERS)}")
    add("--param", action=_GridAxis, type=_parse_param, required=True, metavar="NAME=V1,V2",
        help="a grid axis (repeat for more axes)")  # fmt: skip
    add("--spec", help="base study spec (TOML); the flags below override it")
    add("--world", help="world: double-gyre (default) or gulf")
    add("--n-missions", type=int, help="number of missions (default 10)")
    add("--n-agents", type=int, help="fleet size (default 30)")
    add("--hours", type=float, help="mission length [h] (default 48)")
    add("--seed", type=int, help="root seed (default 0)")
    add("--settings", help="comma-separated settings (default: hc-hc,fc-hc)")
    add("-x", default="dmin_target_km_mean", help="front's first objective (minimised)")
    add("-y", default="disconnection_rate", help="front's second objective (minimised)")


def _base_spec(args: argparse.Namespace) -> StudySpec:
    spec = load_spec(args.spec) if args.spec else StudySpec(n_missions=10, hours=48.0)
    changes: dict[str, Any] = {}
    if args.world is not None and args.world != spec.world.name:
        changes["world"] = WorldSpec(args.world)
    if args.settings is not None:
        changes["settings"] = tuple(s.strip() for s in args.settings.split(",") if s.strip())
    flags = {"n_missions": args.n_missions, "n_agents": args.n_agents, "hours": args.hours,
             "seed": args.seed}  # fmt: skip
    changes.update({k: v for k, v in flags.items() if v is not None})
    return dataclasses.replace(spec, **changes)


def run_command(args: argparse.Namespace, executor: Executor) -> int:
    """Run the sweep command on parsed options: the sweep on ``executor``, then
    ``OUT/sweep.csv`` and ``OUT/pareto.png``; prints the table and its fronts, returns 0.

    Raises
    ------
    StudyError
        A bad spec, an unknown filter or parameter, or what :func:`run_study` refuses.
    """
    df = sweep(_base_spec(args), args.filter, args.param, args.out, executor)
    out = Path(args.out)
    df.to_csv(out / "sweep.csv", index=False)
    png = save_figure(plot_pareto(df, args.x, args.y), out / "pareto.png")
    with pd.option_context("display.width", 200, "display.max_columns", 50):
        print(df.drop(columns="filter").to_string(index=False))
        print(f"\nPareto front ({args.x}, {args.y} minimised):")
        print(pareto_front(df, args.x, args.y).drop(columns="filter").to_string(index=False))
    print(f"\nwrote {out / 'sweep.csv'}\nwrote {png}")
    return 0


if __name__ == "__main__":
    # safeswarm.cli runs the command from the importable analysis.sweep, not from this
    # __main__ copy, so that worker processes unpickle analysis.sweep.SweptFilter by its name
    from safeswarm.cli import module_main

    sys.exit(module_main("sweep"))
