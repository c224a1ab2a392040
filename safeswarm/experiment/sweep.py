"""Parameter sweeps of one safety filter: one study whose filters are the points of a grid.

:func:`sweep` runs one study whose filters are the points of a grid of one filter's
parameters, e.g. LISIC's kappa x rho or the CBF margins. All points are filters of the same
study, so they run on the same missions behind the same HJ tubes (one solve per mission and
setting, shared by every point). It returns one row per (setting, grid point) with the
parameters as columns (:func:`sweep_table`); :func:`safeswarm.analysis.pareto.pareto_front` keeps
the points no other point dominates and :func:`safeswarm.analysis.pareto.plot_pareto` draws them.

A grid parameter is passed to the filter's constructor, unless it is a field of
:class:`~safeswarm.config.SwarmParams` (``kappa``, ``rho``, ``epsilon``, ...) that the
constructor does not take itself: those are set in the copy of the study's fleet parameters
that the filter receives, as for any filter of a study
(:func:`~safeswarm.experiment.builders.build_filter`). The simulator, the planner and the
metrics keep the study's own parameters. ``safeswarm sweep`` (:mod:`safeswarm.cli.study`) is
its command.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd

from safeswarm.evaluation.metrics import METRICS as REGISTRY
from safeswarm.evaluation.metrics import Metric
from safeswarm.experiment import (
    FILTERS,
    Executor,
    FilterSpec,
    StudyError,
    StudySpec,
    run_study,
    summary,
)
from safeswarm.filters import SafetyFilter

__all__ = [
    "RESERVED",
    "SWEEP_METRICS",
    "SWEEP_SEMS",
    "check_grid",
    "grid_filters",
    "sweep",
    "sweep_table",
    "value_text",
]


#: Names that sweep tables have always had for two summary columns.
_SWEEP_NAMES = {
    "reached_fraction_mean": "reached_rate",
    "filter_ms_per_step_mean": "filter_ms_per_step",
}

#: Metric columns of :func:`sweep` -> registry metric; a column holds the metric's
#: :func:`~safeswarm.experiment.results_summary.summary` value (its summary column, by the same name
#: except the two of ``_SWEEP_NAMES``).
SWEEP_METRICS: MappingProxyType[str, Metric] = MappingProxyType(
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
#: Standard-error columns of :func:`sweep`: the summary's s / sqrt(n) of each tested mean of
#: :data:`SWEEP_METRICS` (its ``sem_column``), from which the Pareto figure draws 95 % intervals.
SWEEP_SEMS: tuple[str, ...] = tuple(
    m.sem_column for m in SWEEP_METRICS.values() if m.test is not None and m.kind != "indicator"
)
#: Column names of a sweep table that no grid parameter may take.
RESERVED: frozenset[str] = frozenset(
    {"setting", "filter", "n_runs", "n_errors", *SWEEP_METRICS, *SWEEP_SEMS}
)
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _scalar(value: Any, where: str) -> Any:
    """A grid value as a plain Python scalar (it is stored in the spec's JSON)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{where}: values must be finite, got {value!r}")
    if not isinstance(value, bool | int | float | str):
        raise ValueError(f"{where}: values must be numbers or strings, got {value!r}")
    return value


def value_text(value: Any) -> str:
    """Short exact text of a grid value: "%g" when it reads back equal, else repr."""
    if isinstance(value, float):
        short = f"{value:g}"
        return short if float(short) == value else repr(value)
    return str(value)


def check_grid(grid: Mapping[str, Sequence[Any]]) -> dict[str, list[Any]]:
    """The grid as name -> list of plain scalars, checked.

    At least one axis, valid and unreserved names, non-empty axes of finite numbers or strings
    without repeats.

    Raises
    ------
    ValueError
        What is wrong with the grid, naming the axis.
    """
    if not grid:
        raise ValueError("grid: give at least one parameter")
    axes: dict[str, list[Any]] = {}
    for name, values in grid.items():
        if not _NAME.fullmatch(name) or name in RESERVED or name in ("name", "label"):
            raise ValueError(f"grid: invalid or reserved parameter name {name!r}")
        if isinstance(values, str) or len(values) == 0:
            raise ValueError(f"grid[{name!r}]: give a non-empty sequence of values")
        vals = [_scalar(v, f"grid[{name!r}]") for v in values]
        if len({value_text(v) for v in vals}) != len(vals):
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
    axes = check_grid(grid)
    fixed = {k: v for k, v in (fixed or {}).items() if k not in axes}
    specs = []
    for point in itertools.product(*axes.values()):
        params = dict(zip(axes, point, strict=True))
        label = "_".join([filter_name, *(f"{k}{value_text(v)}" for k, v in params.items())])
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
        ``interference_mean``, ``filter_ms_per_step``, then the standard errors of the
        tested means (:data:`SWEEP_SEMS`: ``dmin_target_km_sem`` [km], ``ipm_sem``,
        ``lambda2_min_sem``). ``attrs["params"]`` lists the parameter columns.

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
    results = run_study(spec, out, executor=executor, filters=filters, progress=progress)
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
        entry.update({name: float(row[m.summary_column]) for name, m in SWEEP_METRICS.items()})
        entry.update({name: float(row[name]) for name in SWEEP_SEMS})
        rows.append(entry)
    df = pd.DataFrame(rows)
    df.attrs["params"] = list(names)
    return df
