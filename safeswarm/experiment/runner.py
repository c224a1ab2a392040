"""Run a study: check it, run every mission (any executor), store one row per run.

One mission is one task (:func:`run_mission`): for each setting it solves the HJ tubes once
(:class:`~safeswarm.experiment.planning.SharedPlan`) and simulates every filter behind the
same performance policy. A run that raises (a filter, the planner, the simulator) becomes a
row with its ``error``; the study goes on. :func:`run_study` checks everything that can be
checked before any work starts, resumes from the run directory, and consolidates.
"""

from __future__ import annotations

import inspect
import sys
import time
import traceback
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr
from tqdm import tqdm

from safeswarm.experiment.executors import Executor, SerialExecutor
from safeswarm.experiment.planning import SharedPlan, SharedPlanPolicy
from safeswarm.experiment.spec import DEFAULT_N_MISSIONS, FilterSpec, StudyError, StudySpec
from safeswarm.experiment.store import RunStore, load_missions
from safeswarm.experiment.worlds import WORLDS, Forecast, World
from safeswarm.filters import (
    FILTERS,
    FilterOutput,
    FilterStatus,
    Observation,
    SafetyFilter,
)
from safeswarm.hjr.planner import HJPlanner
from safeswarm.metrics import evaluate
from safeswarm.missions import Mission
from safeswarm.ocean.base import CurrentField
from safeswarm.sim import simulate

__all__ = [
    "FILTERS",
    "MissionResult",
    "MissionTask",
    "build_filter",
    "build_world",
    "check_study",
    "run_mission",
    "run_study",
]

FilterRegistry = Mapping[str, type[SafetyFilter]]


def build_world(spec: StudySpec) -> World:
    """The study's world, from :data:`WORLDS`; :class:`StudyError` for bad names/parameters."""
    name = spec.world.name
    if name not in WORLDS:
        raise StudyError(f"unknown world {name!r}; known: {sorted(WORLDS)}")
    try:
        return WORLDS[name](**spec.world.kwargs)
    except TypeError as err:
        raise StudyError(f"world {name!r}: {err}") from err


def build_filter(fspec: FilterSpec, spec: StudySpec, registry: FilterRegistry) -> SafetyFilter:
    """A fresh filter: ``cls(params, **kwargs)`` if the constructor takes ``params``."""
    if fspec.name not in registry:
        raise StudyError(f"unknown filter {fspec.name!r}; known: {sorted(registry)}")
    cls = registry[fspec.name]
    kwargs = fspec.kwargs
    if "params" in inspect.signature(cls).parameters:
        kwargs["params"] = spec.swarm
    return cls(**kwargs)


def _study_missions(spec: StudySpec, world: World) -> list[Mission]:
    if spec.missions_file is None:
        n = spec.n_missions or DEFAULT_N_MISSIONS
        return [world.mission(i, spec.seed, spec.n_agents, spec.duration) for i in range(n)]
    missions = load_missions(spec.missions_file)
    if spec.n_missions is not None:
        if spec.n_missions > len(missions):
            raise StudyError(
                f"n_missions = {spec.n_missions} but {spec.missions_file} holds {len(missions)}"
            )
        missions = missions[: spec.n_missions]
    for i, mission in enumerate(missions):
        try:
            world.check_mission(mission)
        except StudyError as err:
            raise StudyError(f"{spec.missions_file}: mission {i}: {err}") from err
    return missions


def check_study(spec: StudySpec, filters: FilterRegistry = FILTERS) -> list[Mission]:
    """Check a study before any work and return its missions.

    Builds the world and every filter once and samples (or loads and checks) the missions.

    Raises
    ------
    StudyError
        Unknown world or filter, bad parameters, missing or invalid missions file, a mission
        outside the world's domain or time range.
    """
    world = build_world(spec)
    for fspec in spec.filters:
        try:
            build_filter(fspec, spec, filters)
        except (TypeError, ValueError) as err:
            if isinstance(err, StudyError):
                raise
            raise StudyError(f"filter {fspec.key!r}: {err}") from err
    return _study_missions(spec, world)


class TimedFilter(SafetyFilter):
    """A filter that also adds up the wall time of its calls."""

    def __init__(self, inner: SafetyFilter) -> None:
        self.inner = inner
        self.name = inner.name
        self.modes = inner.modes
        self.seconds = 0.0
        self.calls = 0

    def reset(self, obs: Observation) -> None:
        self.inner.reset(obs)

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        start = time.perf_counter()
        out = self.inner(obs, u_perf)
        self.seconds += time.perf_counter() - start
        self.calls += 1
        return out


@dataclass(frozen=True)
class MissionTask:
    """Everything a worker needs to run one mission (picklable)."""

    spec: StudySpec
    index: int
    mission: Mission
    filters: FilterRegistry = field(default_factory=lambda: dict(FILTERS))


@dataclass(frozen=True)
class MissionResult:
    """The rows of one mission (one per setting x filter) and its trajectories by file name."""

    index: int
    rows: list[dict[str, Any]]
    trajectories: dict[str, xr.Dataset]


def _error_fields(err: BaseException) -> dict[str, str]:
    """``error``: "Type: message"; ``error_where``: the innermost frame, "file.py:line in f"."""
    frames = traceback.extract_tb(err.__traceback__)
    where = f"{Path(frames[-1].filename).name}:{frames[-1].lineno} in {frames[-1].name}"
    return {"error": f"{type(err).__name__}: {err}", "error_where": where}


def _setting_forecast(
    setting: str, world: World, truth: CurrentField, task: MissionTask
) -> Forecast:
    if setting == "hc-hc":
        return Forecast(planner=truth, filters=truth)
    return world.forecast(task.mission, task.index, task.spec.seed)


def _run_filter(
    task: MissionTask, fspec: FilterSpec, plan: SharedPlan, truth: CurrentField, forecast: Forecast
) -> tuple[dict[str, Any], xr.Dataset]:
    spec = task.spec
    safety = TimedFilter(build_filter(fspec, spec, task.filters))
    start = time.perf_counter()
    traj = simulate(
        task.mission, truth, SharedPlanPolicy(plan), safety, spec.swarm, spec.sim,
        forecast=forecast.filters,
    )  # fmt: skip
    sim_seconds = time.perf_counter() - start
    row: dict[str, Any] = dict(evaluate(traj, spec.swarm))
    row["steps_ok"] = int(np.count_nonzero(traj["status"].values == FilterStatus.OK))
    row["sim_seconds"] = sim_seconds
    row["filter_ms_per_step"] = 1e3 * safety.seconds / max(safety.calls, 1)
    return row, traj


def _run_setting(
    task: MissionTask, setting: str, world: World, truth: CurrentField
) -> tuple[list[dict[str, Any]], dict[str, xr.Dataset]]:
    """The rows (and trajectories) of every filter of one mission in one setting."""
    spec, mission = task.spec, task.mission
    forecast = _setting_forecast(setting, world, truth, task)
    planner = HJPlanner(
        forecast.planner, float(np.min(spec.swarm.u_max_array(mission.n_agents))),
        margin=spec.planner.margin, dx=spec.planner.dx, horizon=spec.planner.horizon,
        scheme=spec.planner.scheme, forecast_every=forecast.every,
        forecast_offset=forecast.offset,
    )  # fmt: skip
    plan: SharedPlan | None = None
    plan_error: dict[str, str] = {}
    try:
        plan = SharedPlan(planner, mission)
    except Exception as err:  # noqa: BLE001 - a failed solve is recorded in the rows
        plan_error = _error_fields(err)
        plan_error["error"] = f"planner: {plan_error['error']}"
    rows: list[dict[str, Any]] = []
    trajectories: dict[str, xr.Dataset] = {}
    for fspec in spec.filters:
        row: dict[str, Any] = {"mission": task.index, "setting": setting, "filter": fspec.key}
        if plan is None:
            row.update(plan_error)
        else:
            try:
                metrics, traj = _run_filter(task, fspec, plan, truth, forecast)
                row.update(metrics, error="", error_where="")
                if spec.save_trajectories:
                    trajectories[f"mission_{task.index:05d}_{setting}_{fspec.key}.nc"] = traj
            except Exception as err:  # noqa: BLE001 - a failing filter is a result row
                row.update(_error_fields(err))
        rows.append(row)
    hj_seconds = float(sum(planner.solve_seconds))  # all solves, lazy ones included
    for row in rows:
        row["hj_seconds"] = hj_seconds
    return rows, trajectories


def run_mission(task: MissionTask) -> MissionResult:
    """Run every setting and filter of one mission (a top-level function for executors).

    Per setting: the forecast source (truth for "hc-hc", the world's forecast for "fc-hc"),
    one :class:`SharedPlan`, then one simulation per filter. Row fields: ``mission``,
    ``setting``, ``filter``, the metrics of :func:`safeswarm.metrics.evaluate`,
    ``steps_ok``, ``hj_seconds`` (solves of the setting, shared by its filters),
    ``sim_seconds``, ``filter_ms_per_step``, ``error`` and ``error_where`` (empty if the run
    succeeded).
    """
    world = build_world(task.spec)
    truth = world.truth(task.mission, task.index, task.spec.seed)
    rows: list[dict[str, Any]] = []
    trajectories: dict[str, xr.Dataset] = {}
    for setting in task.spec.settings:
        setting_rows, setting_trajectories = _run_setting(task, setting, world, truth)
        rows.extend(setting_rows)
        trajectories.update(setting_trajectories)
    return MissionResult(task.index, rows, trajectories)


def run_study(
    spec: StudySpec,
    out: str | Path,
    *,
    executor: Executor | None = None,
    filters: FilterRegistry = FILTERS,
    progress: bool = True,
) -> pd.DataFrame:
    """Run (or resume) a study in the run directory ``out`` and return its results.

    Parameters
    ----------
    spec : StudySpec
        The study.
    out : path
        Run directory (see :mod:`safeswarm.experiment.store`); missions already stored
        there are skipped.
    executor : Executor, optional
        Where missions run (default: :class:`SerialExecutor`).
    filters : mapping, optional
        Filter registry (name -> class); default :data:`FILTERS`.
    progress : bool
        Show a progress bar with ETA on stderr.

    Returns
    -------
    pandas.DataFrame
        One row per mission x setting x filter (also written to ``out/results.parquet``).

    Raises
    ------
    StudyError
        Before any work, for everything :func:`check_study` and :meth:`RunStore.open` check.
    """
    missions = check_study(spec, filters)
    store = RunStore.open(out, spec, missions)
    done = store.completed()
    tasks = [
        MissionTask(spec, i, m, dict(filters)) for i, m in enumerate(missions) if i not in done
    ]
    executor = executor or SerialExecutor()
    with tqdm(
        total=len(missions), initial=len(missions) - len(tasks), unit="mission",
        desc="missions", file=sys.stderr, disable=not progress, dynamic_ncols=True,
    ) as bar:  # fmt: skip
        for result in executor.run(run_mission, tasks):
            store.write_mission(result.index, result.rows, result.trajectories)
            bar.update()
    return store.consolidate(len(missions))
