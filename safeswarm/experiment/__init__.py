"""Studies: many missions x forecast settings x safety filters -> one results table.

``run_study(spec, out)`` runs a :class:`StudySpec` (from TOML with :func:`load_spec`, or
built in code) in a resumable run directory, on any :class:`Executor` (serial, local
processes, Dask), and returns one row per mission x setting x filter;
:func:`summary` / :func:`format_summary` give the paper's table. Modules: ``spec`` (the
spec; ``spec_tables`` its tables), ``worlds`` (missions, truth and forecasts; registry
:data:`WORLDS`), ``sampling`` (the paper's mission sampler), ``planning`` (HJ tubes shared
by the filters of a mission), ``builders`` (world and filters from the spec), ``checks``
(:func:`check_study`, before any work), ``mission_run`` (one mission,
:func:`~safeswarm.experiment.mission_run.run_mission`),
``study`` (the study loop, :func:`run_study`), the run directory ``rundir`` (``layout``:
its files; ``store``: ``RunStore`` writes it; ``run``: ``Run.open(path)`` reads its
spec, missions, results and trajectories; ``replay``: :func:`replay`; ``results``: the
table's columns), ``executors``, ``results_summary`` (:func:`summary`).

This package exports what a study's author uses; the parts of the machinery (one mission's
task and result, the shared plans, the run store, the world protocol's records) are
imported from their modules.
"""

from safeswarm.experiment.builders import FILTERS, build_world
from safeswarm.experiment.checks import check_study
from safeswarm.experiment.executors import (
    DaskExecutor,
    Executor,
    ProcessExecutor,
    SerialExecutor,
    make_executor,
)
from safeswarm.experiment.results_summary import format_summary, summary
from safeswarm.experiment.rundir import DamagedPartWarning, Run
from safeswarm.experiment.rundir.replay import replay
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
from safeswarm.experiment.study import run_study
from safeswarm.experiment.worlds import WORLDS, DoubleGyreWorld, World

__all__ = [
    "FILTERS",
    "SETTINGS",
    "WORLDS",
    "DamagedPartWarning",
    "DaskExecutor",
    "DoubleGyreWorld",
    "Executor",
    "FilterSpec",
    "PlannerSpec",
    "ProcessExecutor",
    "Run",
    "SerialExecutor",
    "StudyError",
    "StudySpec",
    "World",
    "WorldSpec",
    "build_world",
    "check_study",
    "format_summary",
    "load_spec",
    "make_executor",
    "replay",
    "run_study",
    "spec_from_dict",
    "summary",
]
