"""Figures of a study, from its results table, missions and trajectories.

One function per figure, each returning a matplotlib :class:`~matplotlib.figure.Figure`
built with the object-oriented API (no pyplot, no global state):

=========================  ==========================================================
``fig_potential``          the pair potential psi(d) for several kappa (paper Fig. 2)
``fig_missions``           the missions on a map (paper Fig. 3)
``fig_distributions``      IPM and lambda2_min per filter and setting (paper Fig. 4)
``fig_tradeoff``           disconnection rate vs mean d_min(T), with intervals
``fig_theory``             fraction of vessel-steps meeting Eq. 10 (and its implication)
``fig_mission_example``    one mission, several filters side by side (paper Fig. 5)
``fig_energy``             H(t) of one trajectory and the Eq. 10 check over time
=========================  ==========================================================

They live in :mod:`safeswarm.analysis.figures_missions` (the model and single missions),
:mod:`safeswarm.analysis.figures_metrics` (per-mission metrics over the missions) and
:mod:`safeswarm.analysis.figures_tradeoff` (the trade-off), on the shared parts of
:mod:`safeswarm.analysis.figures_base`, and are importable from here. :func:`make_figures` writes
all of them from a run directory. A figure that cannot be drawn from what the run holds
raises :class:`FigureSkipped`; ``make_figures`` prints its reason and goes on with the
others. Rows whose ``error`` is not empty (failed runs) are left out of every statistic.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pandas as pd
import xarray as xr
from matplotlib.figure import Figure

from safeswarm.analysis.figures_base import FigureSkipped, ok_runs
from safeswarm.analysis.figures_metrics import (
    THEORY_COLUMNS,
    fig_distributions,
    fig_theory,
    percent_label,
)
from safeswarm.analysis.figures_missions import (
    choose_example_mission,
    example_note,
    fig_energy,
    fig_mission_example,
    fig_missions,
    fig_potential,
)
from safeswarm.analysis.figures_tradeoff import dmin_km_mean_sem, fig_tradeoff, tradeoff_table
from safeswarm.experiment import Run, build_world, replay
from safeswarm.ocean.base import CurrentField
from safeswarm.viz import save_figure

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
    "ok_runs",
    "percent_label",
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


def _example_trajectories(
    run: Run, index: int, setting: str, keys: Sequence[str]
) -> tuple[dict[str, xr.Dataset], CurrentField]:
    """Saved trajectories of mission ``index`` (and its truth field), else a replay."""
    saved = {k: run.trajectory(index, setting, k) for k in keys}
    trajs = {k: traj for k, traj in saved.items() if traj is not None}
    if len(trajs) == len(saved):
        mission = run.missions[index]
        if mission is None:
            raise FigureSkipped(f"mission {index}: its sampling failed, it has no mission")
        return trajs, build_world(run.spec).truth(mission, index, run.spec.seed)
    trajs, truth = replay(run.root, index, setting, list(keys))
    return {k: trajs[k] for k in keys}, truth


def _read_sweep(
    sweep: pd.DataFrame | str | Path | Sequence[str | Path] | None,
) -> pd.DataFrame | None:
    """The sweep points of a sweep table, or of all the tables a list or tuple of paths names.

    A table of :func:`safeswarm.experiment.sweep.sweep` (grid points as ``filter`` keys, one row per
    setting) gets ``label`` = its ``filter`` (the grid point).
    """
    if sweep is None:
        return None
    if isinstance(sweep, list | tuple):  # several sweeps: their points together
        return pd.concat([_read_sweep(one) for one in sweep], ignore_index=True)
    if isinstance(sweep, pd.DataFrame):
        table = sweep
    elif isinstance(sweep, str | os.PathLike):
        path = Path(sweep)
        table = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    else:
        raise TypeError(f"sweep: expected a table, a path or a list of paths, got {sweep!r}")
    if "label" not in table and {"filter", "setting"} <= set(table):
        table = table.assign(label=table["filter"])
    return table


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
