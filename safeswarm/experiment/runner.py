"""Run a study: check it, run every mission (any executor), store one row per run.

One mission is one task (:func:`run_mission`): it samples the mission (unless the study
reads a missions file), then for each setting it solves the HJ tubes once
(:class:`~safeswarm.experiment.planning.SharedPlan`; in HC-HC the hindcast tube the world
solved while sampling is reused when it matches the planner) and simulates every filter
behind the same performance policy. A run that raises (a filter, the planner, the
simulator) becomes a row with its ``error``; the study goes on. :func:`run_study` checks
everything that can be checked before any work starts, resumes from the run directory, and
consolidates. :func:`replay` re-simulates one mission of a run directory.
"""

from __future__ import annotations

import math
import sys
import time
import traceback
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr
from tqdm import tqdm

from safeswarm.experiment.executors import Executor, SerialExecutor
from safeswarm.experiment.planning import SharedPlan, SharedPlanPolicy
from safeswarm.experiment.spec import DEFAULT_N_MISSIONS, FilterSpec, StudyError, StudySpec
from safeswarm.experiment.store import Run, RunStore, load_missions, trajectory_name
from safeswarm.experiment.worlds import WORLDS, Forecast, Sample, World
from safeswarm.filters import (
    FILTERS,
    FilterOutput,
    FilterStatus,
    Observation,
    SafetyFilter,
    build,
)
from safeswarm.hjr.planner import HJPlanner
from safeswarm.hjr.settings import HJSettings
from safeswarm.hjr.tube import ValueTube
from safeswarm.metrics import evaluate
from safeswarm.missions import Mission
from safeswarm.ocean.base import CurrentField
from safeswarm.sim import simulate
from safeswarm.theory import energy_check

__all__ = [
    "FILTERS",
    "MissionResult",
    "MissionTask",
    "build_filter",
    "build_world",
    "check_study",
    "replay",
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
    """A fresh filter: :func:`safeswarm.filters.build` of the registry's entry, with the
    study's fleet parameters."""
    if fspec.name not in registry:
        raise StudyError(f"unknown filter {fspec.name!r}; known: {sorted(registry)}")
    return build(registry[fspec.name], spec.swarm, **fspec.kwargs)


def n_study_missions(spec: StudySpec) -> int:
    """Number of missions of a sampled study (``n_missions`` or the default)."""
    return spec.n_missions or DEFAULT_N_MISSIONS


def hj_settings(spec: StudySpec, world: World) -> HJSettings:
    """How the study's tubes are solved: the spec's planner settings, with the world's
    ``hj_dx`` where the spec leaves ``dx`` unset."""
    return spec.planner.hj(world.hj_dx)


def _file_missions(spec: StudySpec, world: World) -> list[Mission]:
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


def check_study(spec: StudySpec, filters: FilterRegistry = FILTERS) -> list[Mission] | None:
    """Check a study before any work and return the missions of its missions file.

    Builds the world and every filter once and loads and checks the missions file's
    missions; a study without one samples its missions inside the mission tasks (None).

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
    return None if spec.missions_file is None else _file_missions(spec, world)


class TimedFilter(SafetyFilter):
    """A filter that also times its calls.

    :attr:`ms_per_step` is the mean wall time of the calls after the first: the first call
    of a process also loads compiled kernels (numba, CasADi), which is not the filter's cost.
    """

    def __init__(self, inner: SafetyFilter) -> None:
        self.inner = inner
        self.name = inner.name
        self.modes = inner.modes
        self.first = 0.0
        self.seconds = 0.0
        self.calls = 0

    def reset(self, obs: Observation) -> None:
        self.inner.reset(obs)

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        start = time.perf_counter()
        out = self.inner(obs, u_perf)
        elapsed = time.perf_counter() - start
        if self.calls == 0:
            self.first = elapsed
        else:
            self.seconds += elapsed
        self.calls += 1
        return out

    @property
    def ms_per_step(self) -> float:
        """Mean wall time per call [ms], the first call left out (if there are others)."""
        if self.calls <= 1:
            return 1e3 * self.first
        return 1e3 * self.seconds / (self.calls - 1)


@dataclass(frozen=True)
class MissionTask:
    """Everything a worker needs to run one mission (picklable).

    ``mission`` is None when the task samples it from the world (mission ``index``).
    """

    spec: StudySpec
    index: int
    mission: Mission | None
    filters: FilterRegistry = field(default_factory=lambda: dict(FILTERS))


@dataclass(frozen=True)
class MissionResult:
    """The mission, its rows (one per setting x filter) and its trajectories by file name."""

    index: int
    mission: Mission
    rows: list[dict[str, Any]]
    trajectories: dict[str, xr.Dataset]


def _error_fields(err: BaseException) -> dict[str, str]:
    """``error``: "Type: message"; ``error_where``: the innermost frame, "file.py:line in f"."""
    frames = traceback.extract_tb(err.__traceback__)
    where = f"{Path(frames[-1].filename).name}:{frames[-1].lineno} in {frames[-1].name}"
    return {"error": f"{type(err).__name__}: {err}", "error_where": where}


def _setting_forecast(setting: str, world: World, sample: Sample, task: MissionTask) -> Forecast:
    if setting == "hc-hc":
        return Forecast(planner=sample.truth, filters=sample.truth)
    return world.forecast(sample.mission, task.index, task.spec.seed)


def _run_filter(
    task: MissionTask,
    fspec: FilterSpec,
    plan: SharedPlan,
    sample: Sample,
    forecast: Forecast,
) -> tuple[dict[str, Any], xr.Dataset]:
    spec = task.spec
    safety = TimedFilter(build_filter(fspec, spec, task.filters))
    start = time.perf_counter()
    traj = simulate(
        sample.mission, sample.truth, SharedPlanPolicy(plan), safety, spec.swarm, spec.sim,
        forecast=forecast.filters,
    )  # fmt: skip
    sim_seconds = time.perf_counter() - start
    row: dict[str, Any] = dict(evaluate(traj, spec.swarm))
    row["steps_ok"] = int(np.count_nonzero(traj["status"].values == FilterStatus.OK))
    energy = energy_check(traj, spec.swarm)
    row["energy_holds_fraction"] = energy.attrs["fraction_holds"]
    row["energy_implication_ok_fraction"] = energy.attrs["fraction_implication_ok"]
    row["sim_seconds"] = sim_seconds
    row["filter_ms_per_step"] = safety.ms_per_step
    return row, traj


def _reusable(tube: ValueTube | None, planner: HJPlanner, mission: Mission) -> bool:
    """Whether the sampler's hindcast tube solves the HC-HC planner's problem: solved the same
    way (``HJSettings`` equal), for the same speed and horizon (its grid covers the whole data
    box, the planner's a box around fleet and target)."""
    if tube is None:
        return False
    horizon = planner.horizon or mission.duration
    return (
        tube.settings == planner.settings
        and math.isclose(tube.u_max, planner.u_max)
        and math.isclose(tube.t_end - tube.t0, horizon)
    )


def _run_setting(
    task: MissionTask, setting: str, world: World, sample: Sample
) -> tuple[list[dict[str, Any]], dict[str, xr.Dataset]]:
    """The rows (and trajectories) of every filter of one mission in one setting."""
    spec, mission = task.spec, sample.mission
    forecast = _setting_forecast(setting, world, sample, task)
    u_max = float(np.min(spec.swarm.u_max_array(mission.n_agents)))
    planner = HJPlanner(
        forecast.planner, u_max, margin=spec.planner.margin, horizon=spec.planner.horizon,
        settings=hj_settings(spec, world), schedule=forecast.schedule,
    )  # fmt: skip
    first = sample.hindcast_tube if setting == "hc-hc" else None
    if not _reusable(first, planner, mission):
        first = None
    plan: SharedPlan | None = None
    plan_error: dict[str, str] = {}
    try:
        plan = SharedPlan(planner, mission, first)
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
                metrics, traj = _run_filter(task, fspec, plan, sample, forecast)
                row.update(metrics, error="", error_where="")
                if spec.save_trajectories:
                    trajectories[trajectory_name(task.index, setting, fspec.key)] = traj
            except Exception as err:  # noqa: BLE001 - a failing filter is a result row
                row.update(_error_fields(err))
        rows.append(row)
    hj_seconds = float(sum(planner.solve_seconds))  # all solves, lazy ones included
    for row in rows:
        row["hj_seconds"] = hj_seconds
        row["hj_reused"] = first is not None
    return rows, trajectories


def _sample(task: MissionTask, world: World) -> Sample:
    spec = task.spec
    if task.mission is None:
        return world.sample(task.index, spec.seed, spec.n_agents, spec.duration,
                            hj_settings(spec, world))  # fmt: skip
    return Sample(task.mission, world.truth(task.mission, task.index, spec.seed))


def _mission_run(task: MissionTask) -> tuple[MissionResult, Sample]:
    world = build_world(task.spec)
    sample = _sample(task, world)
    rows: list[dict[str, Any]] = []
    trajectories: dict[str, xr.Dataset] = {}
    for setting in task.spec.settings:
        setting_rows, setting_trajectories = _run_setting(task, setting, world, sample)
        rows.extend(setting_rows)
        trajectories.update(setting_trajectories)
    return MissionResult(task.index, sample.mission, rows, trajectories), sample


def run_mission(task: MissionTask) -> MissionResult:
    """Run every setting and filter of one mission (a top-level function for executors).

    The mission is sampled from the world (``World.sample``) unless the task carries it.
    Per setting: the forecast source (truth for "hc-hc", the world's forecast for "fc-hc"),
    one :class:`SharedPlan`, then one simulation per filter. Row fields: ``mission``,
    ``setting``, ``filter``, the metrics of :func:`safeswarm.metrics.evaluate`,
    ``steps_ok``, ``energy_holds_fraction`` and ``energy_implication_ok_fraction``
    (:func:`safeswarm.theory.energy_check`: fraction of vessel-steps meeting Eq. 10, and
    where "Eq. 10 => dH_i/dt <= 0" holds), ``hj_seconds`` (solves of the setting, shared
    by its filters), ``hj_reused`` (the HC-HC planner took the sampler's hindcast tube),
    ``sim_seconds``, ``filter_ms_per_step`` (:attr:`TimedFilter.ms_per_step`), ``error``
    and ``error_where`` (empty if the run succeeded).
    """
    return _mission_run(task)[0]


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
    n = n_study_missions(spec) if missions is None else len(missions)
    store = RunStore.open(out, spec, missions)
    done = store.completed()
    tasks = [
        MissionTask(spec, i, None if missions is None else missions[i], dict(filters))
        for i in range(n)
        if i not in done
    ]
    executor = executor or SerialExecutor()
    with tqdm(
        total=n, initial=n - len(tasks), unit="mission", desc="missions", file=sys.stderr,
        disable=not progress, dynamic_ncols=True,
    ) as bar:  # fmt: skip
        for result in executor.run(run_mission, tasks):
            store.write_mission(result.index, result.rows, result.trajectories, result.mission)
            bar.update()
    return store.consolidate(n)


def replay(
    run_dir: str | Path | Run,
    index: int,
    setting: str,
    filters: Sequence[str] | None = None,
    registry: FilterRegistry = FILTERS,
) -> tuple[dict[str, xr.Dataset], CurrentField]:
    """Re-simulate mission ``index`` of a run directory in one setting.

    Everything is deterministic in the spec, so the trajectories are those of the study
    (their metrics equal the stored rows).

    Parameters
    ----------
    run_dir : path or Run
        A run directory, finished or not (see :class:`~safeswarm.experiment.store.Run`).
    index : int
        Mission index.
    setting : str
        One of the study's settings.
    filters : sequence of str, optional
        Filter keys to replay (default: all of the study's).

    Returns
    -------
    trajectories : dict
        Filter key -> trajectory Dataset.
    truth : CurrentField
        The field that moved the vessels.

    Raises
    ------
    StudyError
        Not a run directory, a filter, setting or mission not in the study, or a run that
        fails.
    """
    run = run_dir if isinstance(run_dir, Run) else Run.open(run_dir)
    spec = run.spec
    keys = [f.key for f in spec.filters] if filters is None else list(filters)
    unknown = sorted(set(keys) - {f.key for f in spec.filters})
    if unknown:
        raise StudyError(f"replay: filters {unknown} are not in the study")
    if setting not in spec.settings:
        raise StudyError(f"replay: setting {setting!r} is not in the study {list(spec.settings)}")
    if not 0 <= index < run.n_missions:
        raise StudyError(f"replay: mission {index} not in 0..{run.n_missions - 1}")
    mission = None if spec.missions_file is None else run.missions[index]
    sub = replace(spec, settings=(setting,), save_trajectories=True,
                  filters=tuple(f for f in spec.filters if f.key in keys))  # fmt: skip
    result, sample = _mission_run(MissionTask(sub, index, mission, dict(registry)))
    failed = {row["filter"]: row["error"] for row in result.rows if row.get("error")}
    if failed:
        raise StudyError(f"replay: mission {index} failed: {failed}")
    trajs = {key: result.trajectories[trajectory_name(index, setting, key)] for key in keys}
    return trajs, sample.truth
