"""Replaying one mission of a run directory: its trajectories, computed again from the spec.

Everything a study computes is deterministic in its spec, so :func:`replay` gives the
trajectories (and the truth they flew in) of the study's runs, whose metrics equal the
stored rows, whether or not the study saved trajectories.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import xarray as xr

from safeswarm.experiment.builders import FILTERS, FilterRegistry
from safeswarm.experiment.mission_run import (
    MissionTask,
    fault_trajectory_name,
    run_mission_with_sample,
)
from safeswarm.experiment.rundir.run import Run
from safeswarm.experiment.spec import StudyError
from safeswarm.ocean.base import CurrentField

__all__ = ["replay"]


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
        A run directory, finished or not (see :class:`~safeswarm.experiment.rundir.run.Run`).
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
    result, sample = run_mission_with_sample(MissionTask(sub, index, mission, dict(registry)))
    failed = {row["filter"]: row["error"] for row in result.rows if row.get("error")
              and row.get("fault") == fault}  # fmt: skip
    if failed:
        raise StudyError(
            f"replay: mission {index} ({setting}) failed: "
            + "; ".join(f"filter {key}: {error}" for key, error in failed.items())
        )
    if sample is None:  # a failed sampling fails every row, refused above
        raise StudyError(f"replay: mission {index}: its sampling failed")
    level = None if fault is None else levels[fault]
    trajs = {key: result.trajectories[fault_trajectory_name(index, setting, level, key)]
             for key in keys}  # fmt: skip
    return trajs, sample.truth
