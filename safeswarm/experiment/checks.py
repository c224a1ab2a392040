"""The checks of a study before any work: everything that can fail without running a mission.

:func:`check_study` builds the world, the planner's HJ settings and every filter once,
loads and checks a missions file's missions and checks every fleet against the fleet
parameters, the filters and the fault levels, so that a mistyped spec is refused at once, not
in every mission task.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from safeswarm.experiment.builders import (
    FILTERS,
    FilterRegistry,
    build_filter,
    build_world,
    hj_settings,
)
from safeswarm.experiment.rundir.layout import load_missions
from safeswarm.experiment.spec import MAX_HOURS, StudyError, StudySpec
from safeswarm.experiment.worlds import World
from safeswarm.faults import VesselFailure
from safeswarm.filters.registry import min_agents, resolve
from safeswarm.graph import pairwise_distances
from safeswarm.missions import Mission

__all__ = ["check_study"]


def _collided_starts(mission: Mission, r_coll: float) -> tuple[int, int, float] | None:
    """The first pair (i, j, distance) of vessels that start closer than ``r_coll``."""
    d = pairwise_distances(mission.starts)
    i, j = np.nonzero(np.triu(d < r_coll, k=1))
    return None if i.size == 0 else (int(i[0]), int(j[0]), float(d[i[0], j[0]]))


def _file_missions(spec: StudySpec, path: str, world: World) -> list[Mission]:
    """The missions of the study's file ``path`` (its first ``n_missions``), each checked.

    Inside the world (:meth:`World.check_mission`), no longer than :data:`MAX_HOURS`, and no two
    vessels closer than ``swarm.r_coll`` (already collided) at the start. With a split: the
    first ``train + test`` are the pool, of which the study runs its side's (in pool order).
    """
    missions = load_missions(path)
    wanted = spec.n_missions if spec.split is None else spec.split.size
    if wanted is not None:
        if wanted > len(missions):
            what = "n_missions" if spec.split is None else "split: train + test"
            raise StudyError(f"{what} = {wanted} but {spec.missions_file} holds {len(missions)}")
        missions = missions[:wanted]
    if spec.split is not None:
        missions = [missions[spec.pool_index(k)] for k in range(spec.split.count())]
    for i, mission in enumerate(missions):
        where = f"{spec.missions_file}: mission {spec.pool_index(i)}"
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
    """Check every fleet against the speed limit, the filters' least fleets and the faults.

    Against ``swarm.u_max`` (one entry per vessel, if a list), against the smallest fleet of each
    filter (:func:`~safeswarm.filters.registry.min_agents`) and against the vessels a fault level's
    failure names.
    """
    if missions is None:
        fleets = [(spec.n_agents, f"n_agents = {spec.n_agents}")]
    else:
        fleets = [(m.n_agents, f"mission {spec.pool_index(i)} of {spec.missions_file} has "
                   f"{m.n_agents} vessels")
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
            if isinstance(failure, VesselFailure) and any(i >= n for i in failure.vessels):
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
    missions = (
        None if spec.missions_file is None else _file_missions(spec, spec.missions_file, world)
    )
    _check_fleets(spec, filters, missions)
    return missions
