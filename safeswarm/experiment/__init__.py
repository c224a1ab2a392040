"""Studies: many missions x forecast settings x safety filters -> one results table.

``run_study(spec, out)`` runs a :class:`StudySpec` (from TOML with :func:`load_spec`, or
built in code) in a resumable run directory, on any :class:`Executor` (serial, local
processes, Dask), and returns one row per mission x setting x filter;
:func:`summary` / :func:`format_summary` give the paper's table. Modules: ``spec``
(the spec), ``worlds`` (missions, truth and forecasts; registry :data:`WORLDS`),
``planning`` (HJ tubes shared by the filters of a mission), ``runner`` (one mission, a whole
study, :func:`replay`), the run directory (``rundir``: its files; ``store``:
:class:`RunStore` writes it; ``run``: ``Run.open(path)`` reads its spec, missions, results
and trajectories; ``results``: the table's columns), ``executors``, ``table``.
"""

from safeswarm.experiment.executors import (
    DaskExecutor,
    Executor,
    ProcessExecutor,
    SerialExecutor,
    make_executor,
)
from safeswarm.experiment.planning import SharedPlan, SharedPlanPolicy
from safeswarm.experiment.results import TIMING_COLUMNS, normalise_results
from safeswarm.experiment.run import Run
from safeswarm.experiment.rundir import load_missions, trajectory_name
from safeswarm.experiment.runner import (
    FILTERS,
    MissionResult,
    MissionTask,
    build_filter,
    build_world,
    check_study,
    replay,
    run_mission,
    run_study,
)
from safeswarm.experiment.spec import (
    SETTINGS,
    FilterSpec,
    PlannerSpec,
    StudyError,
    StudySpec,
    WorldSpec,
    load_spec,
    spec_from_dict,
)
from safeswarm.experiment.store import DamagedPartWarning, RunStore
from safeswarm.experiment.table import format_summary, summary
from safeswarm.experiment.worlds import (
    WORLDS,
    DoubleGyreWorld,
    Forecast,
    Sample,
    World,
    lattice_offsets,
    mission_rng,
)

__all__ = [
    "FILTERS",
    "SETTINGS",
    "TIMING_COLUMNS",
    "WORLDS",
    "DamagedPartWarning",
    "DaskExecutor",
    "DoubleGyreWorld",
    "Executor",
    "FilterSpec",
    "Forecast",
    "MissionResult",
    "MissionTask",
    "PlannerSpec",
    "ProcessExecutor",
    "Run",
    "RunStore",
    "Sample",
    "SerialExecutor",
    "SharedPlan",
    "SharedPlanPolicy",
    "StudyError",
    "StudySpec",
    "World",
    "WorldSpec",
    "build_filter",
    "build_world",
    "check_study",
    "format_summary",
    "lattice_offsets",
    "load_missions",
    "load_spec",
    "make_executor",
    "mission_rng",
    "normalise_results",
    "replay",
    "run_mission",
    "run_study",
    "spec_from_dict",
    "summary",
    "trajectory_name",
]
