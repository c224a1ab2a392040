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
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr
from tqdm import tqdm

from safeswarm._annotations import check_argument_types
from safeswarm.experiment.executors import Executor, SerialExecutor
from safeswarm.experiment.planning import SharedPlan, SharedPlanPolicy
from safeswarm.experiment.run import Run
from safeswarm.experiment.rundir import load_missions, trajectory_name
from safeswarm.experiment.spec import (
    DEFAULT_N_MISSIONS,
    MAX_HOURS,
    FaultLevel,
    FilterSpec,
    StudyError,
    StudySpec,
)
from safeswarm.experiment.startup import first_note, prepare, running_note, startup_workers
from safeswarm.experiment.store import RunStore
from safeswarm.experiment.worlds import WORLDS, Forecast, Sample, World
from safeswarm.filters import (
    FILTERS,
    FilterOutput,
    FilterStatus,
    Observation,
    SafetyFilter,
    build,
)
from safeswarm.filters.registry import FilterArgumentError, UnknownFilterError, min_agents, resolve
from safeswarm.graph import pairwise_distances
from safeswarm.hjr.planner import HJPlanner
from safeswarm.hjr.settings import HJSettings
from safeswarm.hjr.tube import ValueTube
from safeswarm.metrics import evaluate
from safeswarm.metrics_paper_code import PREFIX as PAPER_CODE
from safeswarm.metrics_paper_code import evaluate_paper_code
from safeswarm.missions import Mission
from safeswarm.ocean.base import CurrentField, OutOfDomainError
from safeswarm.sim import simulate
from safeswarm.theory import energy_check

#: Row columns of the energy check (:func:`safeswarm.theory.energy_check`) and the report
#: attributes they hold: two per vessel-step (the condition's rate, a finding about the
#: currents; the implication, a consistency check) and three per step (how often the
#: condition held for the whole fleet, how often H then fell over the step: the evidence,
#: and how often H fell over any step without edge changes: the baseline).
ENERGY_COLUMNS: dict[str, str] = {
    "energy_holds_fraction": "fraction_holds",
    "energy_implication_ok_fraction": "fraction_implication_ok",
    "energy_predicted_steps_fraction": "fraction_steps_decrease_predicted",
    "energy_predicted_decreased_fraction": "fraction_predicted_steps_decreased",
    "energy_steps_decreased_fraction": "fraction_comparable_steps_decreased",
}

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
    factory = WORLDS[name]
    try:
        return factory(**check_argument_types(factory, spec.world.kwargs, "world"))
    except FilterArgumentError as err:
        raise StudyError(str(err)) from err
    except TypeError as err:
        raise StudyError(f"world {name!r}: {err}") from err


def build_filter(fspec: FilterSpec, spec: StudySpec, registry: FilterRegistry) -> SafetyFilter:
    """A fresh filter: :func:`safeswarm.filters.build` of the registry's entry or of the
    class at the spec's import path (:func:`~safeswarm.filters.registry.resolve`), with the
    study's fleet parameters."""
    try:
        factory = resolve(fspec.target, registry)
    except UnknownFilterError as err:
        raise StudyError(str(err)) from err
    return build(factory, spec.swarm, **fspec.kwargs)


def n_study_missions(spec: StudySpec) -> int:
    """Number of missions of a sampled study (``n_missions`` or the default)."""
    return spec.n_missions or DEFAULT_N_MISSIONS


def hj_settings(spec: StudySpec, world: World) -> HJSettings:
    """How the study's tubes are solved: the spec's planner settings, with the world's
    ``hj_dx`` where the spec leaves ``dx`` unset."""
    return spec.planner.hj(world.hj_dx)


def _collided_starts(mission: Mission, r_coll: float) -> tuple[int, int, float] | None:
    """The first pair (i, j, distance) of vessels that start closer than ``r_coll``."""
    d = pairwise_distances(mission.starts)
    i, j = np.nonzero(np.triu(d < r_coll, k=1))
    return None if i.size == 0 else (int(i[0]), int(j[0]), float(d[i[0], j[0]]))


def _file_missions(spec: StudySpec, world: World) -> list[Mission]:
    """The missions of the study's file (its first ``n_missions``), each checked: inside the
    world (:meth:`World.check_mission`), no longer than :data:`MAX_HOURS`, and no two
    vessels closer than ``swarm.r_coll`` (already collided) at the start."""
    missions = load_missions(spec.missions_file)
    if spec.n_missions is not None:
        if spec.n_missions > len(missions):
            raise StudyError(
                f"n_missions = {spec.n_missions} but {spec.missions_file} holds {len(missions)}"
            )
        missions = missions[: spec.n_missions]
    for i, mission in enumerate(missions):
        where = f"{spec.missions_file}: mission {i}"
        try:
            world.check_mission(mission)
        except StudyError as err:
            raise StudyError(f"{where}: {err}") from err
        if mission.duration > MAX_HOURS * 3600.0:
            raise StudyError(
                f"{where}: duration {mission.duration / 3600.0:g} h ({mission.duration!r} s) is "
                "longer than the longest mission "
                f"(MAX_HOURS = {MAX_HOURS:g} h, ten years)"
            )
        collided = _collided_starts(mission, spec.swarm.r_coll)
        if collided is not None:
            a, b, dist = collided
            raise StudyError(
                f"{where}: vessels {a} and {b} start {dist:.6g} m apart, closer than "
                f"swarm.r_coll = {spec.swarm.r_coll:g} m (they have already collided)"
            )
    return missions


def _check_fleets(
    spec: StudySpec, registry: FilterRegistry, missions: Sequence[Mission] | None
) -> None:
    """Every fleet against ``swarm.u_max`` (one entry per vessel, if a list), against the
    smallest fleet of each filter (:func:`~safeswarm.filters.registry.min_agents`) and
    against the vessels a fault level's failure names."""
    if missions is None:
        fleets = [(spec.n_agents, f"n_agents = {spec.n_agents}")]
    else:
        fleets = [(m.n_agents, f"mission {i} of {spec.missions_file} has {m.n_agents} vessels")
                  for i, m in enumerate(missions)]  # fmt: skip
    for n, fleet in fleets:
        if isinstance(spec.swarm.u_max, np.ndarray) and spec.swarm.u_max.size != n:
            raise StudyError(
                f"swarm.u_max: has {spec.swarm.u_max.size} entries (one per vessel) but {fleet}"
            )
        for fspec in spec.filters:
            least = min_agents(resolve(fspec.target, registry))
            if n < least:
                raise StudyError(
                    f"filter {fspec.key!r}: needs at least {least} vessels, but {fleet}"
                )
        for level in spec.faults:
            failure = level.faults.kind("failure")
            if failure is not None and any(i >= n for i in failure.vessels):
                raise StudyError(
                    f"faults {level.key!r}: failure.vessels {list(failure.vessels)} are not "
                    f"all in the fleet, but {fleet}"
                )


def check_study(spec: StudySpec, filters: FilterRegistry = FILTERS) -> list[Mission] | None:
    """Check a study before any work and return the missions of its missions file.

    Builds the world, the planner's HJ settings and every filter once (which checks the
    filters' argument types against their constructors,
    :func:`~safeswarm.filters.registry.check_argument_types`), loads and checks the
    missions file's missions, and checks every fleet (sampled studies: ``n_agents``; a
    missions file: each mission's) against ``swarm.u_max`` and the filters' smallest fleets.
    A study without a missions file samples its missions inside the mission tasks (None).

    Raises
    ------
    StudyError
        Unknown world or filter (a registered name, or a ``module:Class`` import path
        that does not import or is no filter), bad parameters or argument types, missing or invalid
        missions file, a mission outside the world's domain or time range, longer than
        :data:`~safeswarm.experiment.spec.MAX_HOURS` or with vessels closer than
        ``swarm.r_coll`` at the start, a per-vessel ``u_max`` of another length than a
        fleet, a fleet too small for a filter (the reactive one needs 3 vessels).
    """
    world = build_world(spec)
    try:
        hj_settings(spec, world)
    except ValueError as err:
        raise StudyError(f"planner: {err}") from err
    for fspec in spec.filters:
        try:
            build_filter(fspec, spec, filters)
        except (TypeError, ValueError) as err:
            if isinstance(err, StudyError):
                raise
            raise StudyError(f"filter {fspec.key!r}: {err}") from err
    missions = None if spec.missions_file is None else _file_missions(spec, world)
    _check_fleets(spec, filters, missions)
    return missions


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
    """The mission, its rows (one per setting x fault level x filter) and its trajectories
    by file name.

    ``mission`` is None when the task could not sample it: every row then carries the
    sampling error.
    """

    index: int
    mission: Mission | None
    rows: list[dict[str, Any]]
    trajectories: dict[str, xr.Dataset]


def _error_fields(err: BaseException, stage: str = "") -> dict[str, str]:
    """``error``: "Type: message" (after "stage: " if given); ``error_where``: the innermost
    frame, "file.py:line in f"."""
    frames = traceback.extract_tb(err.__traceback__)
    where = f"{Path(frames[-1].filename).name}:{frames[-1].lineno} in {frames[-1].name}"
    prefix = f"{stage}: " if stage else ""
    return {"error": f"{prefix}{type(err).__name__}: {err}", "error_where": where}


def _setting_forecast(setting: str, world: World, sample: Sample, task: MissionTask) -> Forecast:
    if setting == "hc-hc":
        return Forecast(planner=sample.truth, filters=sample.truth)
    return world.forecast(sample.mission, task.index, task.spec.seed)


#: Stream of the fault realisations: level ``j`` of mission ``i`` draws from
#: ``default_rng([seed, i, FAULT_STREAM, j])`` (streams 0 and 1: the mission, the forecast).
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
    rng = np.random.default_rng([spec.seed, task.index, FAULT_STREAM, j])
    start = time.perf_counter()
    traj = simulate(
        sample.mission, sample.truth, SharedPlanPolicy(plan), safety, spec.swarm, spec.sim,
        forecast=forecast.filters, faults=None if faults is None else faults.faults,
        fault_rng=None if faults is None else rng,
    )  # fmt: skip
    sim_seconds = time.perf_counter() - start
    row: dict[str, Any] = dict(evaluate(traj, spec.swarm))
    # the same metrics as the original notebooks computed Table I
    row.update({PAPER_CODE + k: v for k, v in evaluate_paper_code(traj, spec.swarm).items()})
    row["steps_ok"] = int(np.count_nonzero(traj["status"].values == FilterStatus.OK))
    energy = energy_check(traj, spec.swarm)
    for column, attr in ENERGY_COLUMNS.items():
        row[column] = energy.attrs[attr]
    row["sim_seconds"] = sim_seconds
    row["filter_ms_per_step"] = safety.ms_per_step
    return row, traj


def _trajectory_name(index: int, setting: str, level: FaultLevel | None, key: str) -> str:
    """:func:`trajectory_name`, the fault level's key joined to the setting's
    (``mission_00003_hc-hc_noise_sigma50_lisic.nc``) in a study with fault levels."""
    return trajectory_name(index, setting if level is None else f"{setting}_{level.key}", key)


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
) -> tuple[list[dict[str, Any]], dict[str, xr.Dataset], bool]:
    """The rows (and trajectories) of every filter of one mission in one setting, and
    whether a vessel of some filter left the data (an :class:`OutOfDomainError`).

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
                    name = _trajectory_name(task.index, setting, level[1], fspec.key)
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
    """The task's mission (sampled by the world unless the task carries it) and its truth."""
    spec = task.spec
    if task.mission is None:
        return world.sample(task.index, spec.seed, spec.n_agents, spec.duration,
                            hj_settings(spec, world))  # fmt: skip
    return Sample(task.mission, world.truth(task.mission, task.index, spec.seed))


def _mission_run(task: MissionTask) -> tuple[MissionResult, Sample | None]:
    """Every setting and filter of one mission, and its sample (None if sampling failed:
    then every setting x filter has a row with the error, "sampling: ...").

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
    """:func:`_mission_run` on one world, and whether a vessel left that world's data."""
    try:
        sample = _sample(task, world)
    except Exception as err:  # noqa: BLE001 - a failed sampling is recorded in the rows
        failure = _error_fields(err, "sampling")
        rows = [
            {**_row_head(task, setting, level, fspec.key), **failure}
            for setting in task.spec.settings
            for _, level in _fault_levels(task.spec)
            for fspec in task.spec.filters
        ]
        return MissionResult(task.index, None, rows, {}), None, False
    rows: list[dict[str, Any]] = []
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
    :func:`safeswarm.metrics.evaluate`, the same metrics as the original notebooks
    computed them (``paper_code_*``,
    :func:`safeswarm.metrics_paper_code.evaluate_paper_code`), ``steps_ok``, the energy
    check's fractions (:data:`ENERGY_COLUMNS`), ``hj_seconds`` (solves of the setting, shared
    by its filters), ``hj_reused`` (the HC-HC planner took the sampler's hindcast tube),
    ``sim_seconds``, ``filter_ms_per_step`` (:attr:`TimedFilter.ms_per_step`),
    ``data_box_widenings`` (how often the mission ran again on a wider data box, see
    :func:`_mission_run`), ``error`` and ``error_where`` (empty if the run succeeded).

    Nothing of one mission stops the study: a sampling that raises gives every setting x
    filter a row with ``error`` "sampling: Type: message" (and ``MissionResult.mission``
    None); a setting whose forecast, planner or first HJ solve raises gives its filters
    rows with "forecast: ..." or "planner: ..." (``hj_seconds`` NaN if no planner was
    built); a filter or simulation that raises gives its own row the error.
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
        Run directory (see :mod:`safeswarm.experiment.rundir`); missions already stored
        there are skipped.
    executor : Executor, optional
        Where missions run (default: :class:`SerialExecutor`).
    filters : mapping, optional
        Filter registry (name -> class); default :data:`FILTERS`.
    progress : bool
        Show on stderr what is prepared before the missions start (one line each, with its
        time) and a progress bar with ETA whose postfix names what the first missions do
        (:mod:`safeswarm.experiment.startup`).

    Returns
    -------
    pandas.DataFrame
        One row per mission x setting x filter (also written to ``out/results.parquet``).

    Raises
    ------
    StudyError
        Before any work, for everything :func:`check_study` and :meth:`RunStore.open` check
        (the run directory in use by another study, not this study's, damaged or not
        writable); at the end, a part damaged while the study ran (rerun to recompute it).

    Notes
    -----
    The run directory stays locked while the study runs. Stored parts are verified first
    (:meth:`RunStore.verified`: damaged ones are moved aside with a warning and computed
    again). The tasks are generated as the executor asks for them, so the task list of a
    study is never built whole. Before the first task, the main process builds what every
    worker would otherwise build at the same time (:func:`~safeswarm.experiment.startup.
    prepare`: the disk-cached coast raster of a sampled study); the results do not change.
    """
    missions = check_study(spec, filters)
    n = n_study_missions(spec) if missions is None else len(missions)
    executor = executor or SerialExecutor()
    with RunStore.open(out, spec, missions) as store:
        done = store.verified(n)
        world = build_world(spec)
        if len(done) < n:
            prepare(spec, world, hj_settings(spec, world), executor,
                    sys.stderr if progress else None)  # fmt: skip
        with tqdm(
            total=n, initial=len(done), unit="mission", desc="missions", file=sys.stderr,
            disable=not progress, dynamic_ncols=True,
        ) as bar:  # fmt: skip
            serial, sampled = isinstance(executor, SerialExecutor), missions is None

            def tasks() -> Iterator[MissionTask]:
                """The missions left, each saying on the bar that it starts (serial: it
                runs now; otherwise the first says the workers start up)."""
                for count, i in enumerate(i for i in range(n) if i not in done):
                    if count == 0:
                        bar.set_postfix_str(first_note(executor, world, i, sampled))
                    elif serial:
                        bar.set_postfix_str(running_note(i, sampled))
                    yield MissionTask(spec, i, None if sampled else missions[i], dict(filters))

            for count, result in enumerate(executor.run(run_mission, tasks()), start=1):
                store.write_mission(result.index, result.rows, result.trajectories,
                                    result.mission)  # fmt: skip
                if not serial and count == startup_workers(executor):
                    bar.set_postfix_str("", refresh=False)  # the workers have started up
                bar.update()
        return store.consolidate(n)


def replay(
    run_dir: str | Path | Run,
    index: int,
    setting: str,
    filters: Sequence[str] | None = None,
    registry: FilterRegistry = FILTERS,
    fault: str | None = None,
) -> tuple[dict[str, xr.Dataset], CurrentField]:
    """Re-simulate mission ``index`` of a run directory in one setting.

    Everything is deterministic in the spec, so the trajectories are those of the study
    (their metrics equal the stored rows).

    Parameters
    ----------
    run_dir : path or Run
        A run directory, finished or not (see :class:`~safeswarm.experiment.run.Run`).
    index : int
        Mission index.
    setting : str
        One of the study's settings.
    filters : sequence of str, optional
        Filter keys to replay (default: all of the study's).
    fault : str, optional
        The fault level (its key, the ``fault`` column), required in a study with fault
        levels and refused in one without.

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
    levels = {level.key: level for level in spec.faults}
    if (fault is None) != (not levels) or (fault is not None and fault not in levels):
        raise StudyError(f"replay: fault {fault!r}: the study's fault levels are {list(levels)}")
    mission = None if spec.missions_file is None else run.missions[index]
    sub = replace(spec, settings=(setting,), save_trajectories=True,
                  filters=tuple(f for f in spec.filters if f.key in keys))  # fmt: skip
    result, sample = _mission_run(MissionTask(sub, index, mission, dict(registry)))
    failed = {row["filter"]: row["error"] for row in result.rows if row.get("error")
              and row.get("fault") == fault}  # fmt: skip
    if failed:
        raise StudyError(f"replay: mission {index} failed: {failed}")
    level = None if fault is None else levels[fault]
    trajs = {key: result.trajectories[_trajectory_name(index, setting, level, key)]
             for key in keys}  # fmt: skip
    return trajs, sample.truth
