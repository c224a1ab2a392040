"""One mission of a study: every setting, fault level and filter, one row each.

One mission is one task (:func:`run_mission`): it samples the mission (unless the study
reads a missions file), then for each setting it solves the HJ tubes once
(:class:`~safeswarm.experiment.planning.SharedPlan`; in HC-HC the hindcast tube the world
solved while sampling is reused when it matches the planner) and simulates every filter
behind the same performance policy. A run's metric columns are
:func:`safeswarm.evaluation.row.result_row`'s. A run that raises (a filter, the planner, the
simulator) becomes a row with its ``error``; the study goes on.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from safeswarm.evaluation.row import result_row
from safeswarm.experiment.builders import (
    FILTERS,
    FilterRegistry,
    build_filter,
    build_world,
    hj_settings,
)
from safeswarm.experiment.planning import SharedPlan, SharedPlanPolicy
from safeswarm.experiment.rundir.layout import trajectory_name
from safeswarm.experiment.spec import FaultLevel, FilterSpec, StudySpec
from safeswarm.experiment.worlds import Forecast, Sample, World
from safeswarm.filters import FilterOutput, Observation, SafetyFilter
from safeswarm.hjr.planner import HJPlanner
from safeswarm.hjr.tube import ValueTube
from safeswarm.missions import Mission
from safeswarm.ocean.base import OutOfDomainError
from safeswarm.sim import simulate

__all__ = [
    "FAULT_STREAM",
    "MissionResult",
    "MissionTask",
    "TimedFilter",
    "fault_trajectory_name",
    "run_mission",
    "run_mission_with_sample",
]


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
        """Reset the wrapped filter."""
        self.inner.reset(obs)

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        """The wrapped filter's output, its wall time added to the totals."""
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
    """The mission, its rows and its trajectories by file name.

    One row per setting x fault level x filter.

    ``mission`` is None when the task could not sample it: every row then carries the
    sampling error.
    """

    index: int
    mission: Mission | None
    rows: list[dict[str, Any]]
    trajectories: dict[str, xr.Dataset]


def _error_fields(err: BaseException, stage: str = "") -> dict[str, str]:
    """``error``: "Type: message" (after "stage: " if given).

    ``error_where``: the innermost frame, "file.py:line in f".
    """
    frames = traceback.extract_tb(err.__traceback__)
    where = f"{Path(frames[-1].filename).name}:{frames[-1].lineno} in {frames[-1].name}"
    prefix = f"{stage}: " if stage else ""
    return {"error": f"{prefix}{type(err).__name__}: {err}", "error_where": where}


def _setting_forecast(setting: str, world: World, sample: Sample, task: MissionTask) -> Forecast:
    if setting == "hc-hc":
        return Forecast(planner=sample.truth, filters=sample.truth)
    return world.forecast(sample.mission, task.spec.pool_index(task.index), task.spec.seed)


#: Stream of the fault realisations: level ``j`` of mission ``i`` draws from
#: ``default_rng([seed, i, FAULT_STREAM, j])`` (streams 0 and 1: the mission, the forecast;
#: 3: the split, :data:`~safeswarm.experiment.splits.SPLIT_STREAM`). In a study of one side of
#: a split, i is the mission's index in the pool (:meth:`StudySpec.pool_index`).
FAULT_STREAM = 2


def _fault_levels(spec: StudySpec) -> list[tuple[int, FaultLevel | None]]:
    """(index, level) of the study's fault levels; [(0, None)] for a study without."""
    return list(enumerate(spec.faults)) or [(0, None)]


def _row_head(task: MissionTask, setting: str, level: FaultLevel | None, key: str) -> dict:
    """The key columns of a row (``fault`` only in a study with fault levels)."""
    fault = {} if level is None else {"fault": level.key}
    return {"mission": task.index, "setting": setting, **fault, "filter": key}


def _run_filter(
    task: MissionTask,
    fspec: FilterSpec,
    plan: SharedPlan,
    sample: Sample,
    forecast: Forecast,
    level: tuple[int, FaultLevel | None] = (0, None),
) -> tuple[dict[str, Any], xr.Dataset]:
    spec = task.spec
    safety = TimedFilter(build_filter(fspec, spec, task.filters))
    j, faults = level
    rng = np.random.default_rng([spec.seed, spec.pool_index(task.index), FAULT_STREAM, j])
    start = time.perf_counter()
    traj = simulate(
        sample.mission, sample.truth, SharedPlanPolicy(plan), safety, spec.swarm, spec.sim,
        forecast=forecast.filters, faults=None if faults is None else faults.faults,
        fault_rng=None if faults is None else rng,
    )  # fmt: skip
    sim_seconds = time.perf_counter() - start
    row = result_row(traj, spec.swarm)
    row["sim_seconds"] = sim_seconds
    row["filter_ms_per_step"] = safety.ms_per_step
    return row, traj


def fault_trajectory_name(index: int, setting: str, level: FaultLevel | None, key: str) -> str:
    """The file name of a trajectory in a study with fault levels.

    :func:`trajectory_name`, the fault level's key joined to the setting's
    (``mission_00003_hc-hc_noise_sigma50_lisic.nc``).
    """
    return trajectory_name(index, setting if level is None else f"{setting}_{level.key}", key)


def _reusable(tube: ValueTube | None, planner: HJPlanner, mission: Mission) -> bool:
    """Whether the sampler's hindcast tube solves the HC-HC planner's problem.

    Solved the same way (``HJSettings`` equal), for the same speed and horizon (its grid covers the
    whole data box, the planner's a box around fleet and target).
    """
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
) -> tuple[list[dict[str, Any]], dict[str, xr.Dataset], bool]:
    """The rows (and trajectories) of every filter of one mission in one setting.

    And whether a vessel of some filter left the data (an :class:`OutOfDomainError`).

    A set-up that raises (the forecast, the planner, the shared plan's first solve) gives
    every filter of the setting a row with that error ("forecast: ..." or "planner: ...").
    """
    spec, mission = task.spec, sample.mission
    planner: HJPlanner | None = None
    first: ValueTube | None = None
    plan: SharedPlan | None = None
    setup_error: dict[str, str] = {}
    stage = "forecast"
    try:
        forecast = _setting_forecast(setting, world, sample, task)
        stage = "planner"
        u_max = float(np.min(spec.swarm.u_max_array(mission.n_agents)))
        planner = HJPlanner(
            forecast.planner, u_max, margin=spec.planner.margin, horizon=spec.planner.horizon,
            settings=hj_settings(spec, world), schedule=forecast.schedule,
        )  # fmt: skip
        first = sample.hindcast_tube if setting == "hc-hc" else None
        if not _reusable(first, planner, mission):
            first = None
        plan = SharedPlan(planner, mission, first)
    except Exception as err:  # noqa: BLE001 - a failed set-up is recorded in the rows
        setup_error = _error_fields(err, stage)
    rows: list[dict[str, Any]] = []
    trajectories: dict[str, xr.Dataset] = {}
    left_data = False
    for level, fspec in ((lv, f) for lv in _fault_levels(spec) for f in spec.filters):
        row: dict[str, Any] = _row_head(task, setting, level[1], fspec.key)
        if plan is None:
            row.update(setup_error)
        else:
            try:
                metrics, traj = _run_filter(task, fspec, plan, sample, forecast, level)
                row.update(metrics, error="", error_where="")
                if spec.save_trajectories:
                    name = fault_trajectory_name(task.index, setting, level[1], fspec.key)
                    trajectories[name] = traj
            except Exception as err:  # noqa: BLE001 - a failing filter is a result row
                row.update(_error_fields(err))
                left_data = left_data or isinstance(err, OutOfDomainError)
        rows.append(row)
    # all solves, lazy ones included (none if the planner could not be built)
    hj_seconds = float(sum(planner.solve_seconds)) if planner is not None else math.nan
    for row in rows:
        row["hj_seconds"] = hj_seconds
        row["hj_reused"] = first is not None
    return rows, trajectories, left_data


def _sample(task: MissionTask, world: World) -> Sample:
    """The task's mission (sampled by the world unless the task carries it) and its truth.

    Both drawn as the pool's mission :meth:`StudySpec.pool_index` of the task's index.
    """
    spec = task.spec
    pool = spec.pool_index(task.index)
    if task.mission is None:
        return world.sample(pool, spec.seed, spec.n_agents, spec.duration,
                            hj_settings(spec, world))  # fmt: skip
    return Sample(task.mission, world.truth(task.mission, pool, spec.seed))


def run_mission_with_sample(task: MissionTask) -> tuple[MissionResult, Sample | None]:
    """Every setting and filter of one mission, and its sample.

    The sample is None if sampling failed: then every setting x filter has a row with the error,
    "sampling: ...".

    If a vessel of any filter leaves the data (an :class:`OutOfDomainError`) and the world
    can widen its data box (an optional ``World.widened()`` returning a world with a larger
    box and the same missions, or None), the whole mission is run again on the widened
    world, every setting and filter, so that all filters of a mission fly the same truth;
    the rows record how often (``data_box_widenings``).
    """
    world = build_world(task.spec)
    widenings = 0
    while True:
        result, sample, left_data = _mission_attempt(task, world)
        widen = getattr(world, "widened", None)
        wider = widen() if left_data and widen is not None else None
        if wider is None:
            break
        world, widenings = wider, widenings + 1
    for row in result.rows:
        row["data_box_widenings"] = widenings
    return result, sample


def _mission_attempt(task: MissionTask, world: World) -> tuple[MissionResult, Sample | None, bool]:
    """:func:`run_mission_with_sample` on one world, and whether a vessel left that world's data."""
    try:
        sample = _sample(task, world)
    except Exception as err:  # noqa: BLE001 - a failed sampling is recorded in the rows
        failure = _error_fields(err, "sampling")
        rows: list[dict[str, Any]] = [
            {**_row_head(task, setting, level, fspec.key), **failure}
            for setting in task.spec.settings
            for _, level in _fault_levels(task.spec)
            for fspec in task.spec.filters
        ]
        return MissionResult(task.index, None, rows, {}), None, False
    rows = []
    trajectories: dict[str, xr.Dataset] = {}
    left_data = False
    for setting in task.spec.settings:
        setting_rows, setting_trajectories, left = _run_setting(task, setting, world, sample)
        rows.extend(setting_rows)
        trajectories.update(setting_trajectories)
        left_data = left_data or left
    return MissionResult(task.index, sample.mission, rows, trajectories), sample, left_data


def run_mission(task: MissionTask) -> MissionResult:
    """Run every setting and filter of one mission (a top-level function for executors).

    The mission is sampled from the world (``World.sample``) unless the task carries it.
    Per setting: the forecast source (truth for "hc-hc", the world's forecast for "fc-hc"),
    one :class:`SharedPlan`, then one simulation per fault level (if the study has any) and
    filter, the level's faults drawn from ``default_rng([seed, index, FAULT_STREAM, level])``
    whatever the setting and the filter. Row fields: ``mission``, ``setting``, ``fault``
    (the level's key, only in a study with fault levels), ``filter``, the metrics of
    :func:`safeswarm.evaluation.metrics.evaluate`, the same metrics as the original notebooks
    computed them (``paper_code_*``,
    :func:`safeswarm.evaluation.paper_code.evaluate_paper_code`), ``steps_ok``, the energy
    check's fractions (:data:`~safeswarm.evaluation.row.ENERGY_COLUMNS`; these are
    :func:`~safeswarm.evaluation.row.result_row`'s), ``hj_seconds`` (solves of the setting,
    shared by its filters), ``hj_reused`` (the HC-HC planner took the sampler's hindcast tube),
    ``sim_seconds``, ``filter_ms_per_step`` (:attr:`TimedFilter.ms_per_step`),
    ``data_box_widenings`` (how often the mission ran again on a wider data box, see
    :func:`run_mission_with_sample`), ``error`` and ``error_where`` (empty if the run succeeded).

    Nothing of one mission stops the study: a sampling that raises gives every setting x
    filter a row with ``error`` "sampling: Type: message" (and ``MissionResult.mission``
    None); a setting whose forecast, planner or first HJ solve raises gives its filters
    rows with "forecast: ..." or "planner: ..." (``hj_seconds`` NaN if no planner was
    built); a filter or simulation that raises gives its own row the error.
    """
    return run_mission_with_sample(task)[0]
