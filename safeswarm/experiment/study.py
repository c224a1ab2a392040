"""The study loop: check a study, run every mission left on an executor, store each one.

:func:`run_study` checks everything that can be checked before any work starts
(:func:`~safeswarm.experiment.checks.check_study`), opens (or resumes) the run directory,
hands the missions not yet done to the executor one task at a time, stores each result as
it comes back, shows a progress bar, and consolidates the results.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
from tqdm import tqdm

from safeswarm.experiment.builders import (
    FILTERS,
    FilterRegistry,
    build_world,
    hj_settings,
    n_study_missions,
)
from safeswarm.experiment.checks import check_study
from safeswarm.experiment.executors import Executor, SerialExecutor
from safeswarm.experiment.mission_run import MissionTask, run_mission
from safeswarm.experiment.rundir.store import RunStore
from safeswarm.experiment.spec import StudySpec
from safeswarm.experiment.startup import first_note, prepare, running_note, startup_workers

__all__ = ["run_study"]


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
        Run directory (see :mod:`safeswarm.experiment.rundir.layout`); missions already stored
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
    worker would otherwise build at the same time
    (:func:`~safeswarm.experiment.startup.prepare`: the disk-cached coast raster of a sampled
    study); the results do not change.

    Examples
    --------
    One sampled mission of four vessels for 2 h on the double gyre, hindcast only, with no
    safety layer and with LISIC (a coarse ENO2 planner grid keeps it quick), in a temporary
    run directory: one row per mission x setting x filter. The passthrough never changes
    the performance control; LISIC does.

    >>> import tempfile
    >>> from pathlib import Path
    >>> from safeswarm.experiment import (FilterSpec, PlannerSpec, StudySpec, WorldSpec,
    ...                                   run_study)
    >>> spec = StudySpec(world=WorldSpec("double-gyre"),
    ...                  filters=(FilterSpec("passthrough"), FilterSpec("lisic")),
    ...                  settings=("hc-hc",), n_missions=1, n_agents=4, hours=2.0,
    ...                  planner=PlannerSpec(dx=10_000.0, scheme="eno2"))
    >>> tmp = tempfile.TemporaryDirectory()
    >>> results = run_study(spec, Path(tmp.name) / "run", progress=False)
    >>> print(results[["mission", "setting", "filter", "n_agents", "duration"]].to_string())
       mission setting       filter  n_agents  duration
    0        0   hc-hc  passthrough         4    7200.0
    1        0   hc-hc        lisic         4    7200.0
    >>> interference = results.set_index("filter")["mean_interference"]
    >>> float(interference["passthrough"]), bool(interference["lisic"] > 0)
    (0.0, True)
    >>> bool((results["error"] == "").all())  # no mission failed
    True
    >>> sorted(p.name for p in (Path(tmp.name) / "run").glob("*.json"))
    ['missions.json', 'provenance.json', 'spec.json']
    >>> tmp.cleanup()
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
                """The missions left, each saying on the bar that it starts.

                Serial: it runs now; otherwise the first says the workers start up.
                """
                for count, i in enumerate(i for i in range(n) if i not in done):
                    if count == 0:
                        bar.set_postfix_str(first_note(executor, world, i, sampled))
                    elif serial:
                        bar.set_postfix_str(running_note(i, sampled))
                    yield MissionTask(
                        spec, i, None if missions is None else missions[i], dict(filters)
                    )

            for count, result in enumerate(executor.run(run_mission, tasks()), start=1):
                store.write_mission(result.index, result.rows, result.trajectories,
                                    result.mission)  # fmt: skip
                if not serial and count == startup_workers(executor):
                    bar.set_postfix_str("", refresh=False)  # the workers have started up
                bar.update()
        return store.consolidate(n)
