"""A study's start-up, said while it happens.

What the main process prepares before the missions start and what the first missions spend their
time on.

A fresh process spends its first mission on more than the mission: importing the package
(2-5 s), loading the numba kernels compiled with ``cache=True`` (about 1 s; compiling them,
the first run after an install, takes much longer), GSHHG's land tiles and the land and
coast rasters of :func:`safeswarm.ocean.land.cached_raster` (memory-mapped from the disk
cache; built the first time on a machine). Each worker process does this for itself, at the
same time as the others, so a study shows no finished mission for the first missions'
whole length (on 2 cores: about 50 s for the 20 missions of ``safeswarm compare``).

:func:`prepare` builds, in the main process and before any worker starts, the one raster
that every worker of a sampled study would otherwise build at the same time: the
coast-distance raster of the sampling box (the sampler's, kept in the disk cache and
memory-mapped by every process). Found in the cache it costs about 0.03 s; the first time on
a machine it costs one build (10-35 s and about 1 GB) instead of one per worker at once. It
is done only where the workers share this machine's disk cache (serial, process pool, local
Dask). :func:`first_note` and :func:`running_note` are the progress
bar's postfix: what comes before the first result (the workers' start-up, or this process's
in a serial study), then, serially, the mission running now.
"""

from __future__ import annotations

import time
from typing import TextIO

from safeswarm.experiment.executors import DaskExecutor, Executor, ProcessExecutor, SerialExecutor
from safeswarm.experiment.spec import StudySpec
from safeswarm.experiment.worlds import World
from safeswarm.experiment.worlds.sampled import SampledWorld
from safeswarm.hjr.settings import HJSettings

__all__ = ["first_note", "prepare", "running_note", "startup_workers"]


def _shares_disk_cache(executor: Executor) -> bool:
    """Whether the executor's workers run on this machine (and so read its raster cache)."""
    if isinstance(executor, DaskExecutor):
        return executor.address == "local"
    return isinstance(executor, SerialExecutor | ProcessExecutor)


def prepare(
    spec: StudySpec, world: World, hj: HJSettings, executor: Executor, log: TextIO | None
) -> None:
    """Build in this process what every worker would build for itself at the same time.

    For a sampled study (no missions file) on a :class:`SampledWorld` whose workers share
    this machine's disk cache: :meth:`SampledWorld.prepare_sampling` for the study's fleet
    size, duration and HJ settings, which builds (or opens) the coast-distance raster of
    the sampling box in the disk cache. The missions build the same sampler from the same
    cache, so their results do not change. A failure here (the raster cannot be built) is
    raised: every mission's sampling would meet it.

    Parameters
    ----------
    spec, world, hj
        The study, its world and its HJ settings (:func:`~safeswarm.experiment.builders.
        hj_settings`).
    executor
        Where the missions will run.
    log
        Where to say what is prepared and how long it took (one line each), or None.
    """
    if spec.missions_file is not None or not isinstance(world, SampledWorld):
        return
    if not _shares_disk_cache(executor):
        return
    what = "coast-distance raster of the sampling box (disk cache, shared by the workers)"
    if log is not None:
        print(f"safeswarm: preparing the {what} ...", end="", file=log, flush=True)
    start = time.perf_counter()
    world.prepare_sampling(spec.n_agents, spec.duration, hj)
    if log is not None:
        print(f" ready in {time.perf_counter() - start:.1f} s", file=log, flush=True)


def startup_workers(executor: Executor) -> int:
    """How many processes start up before their first mission.

    1 for the serial executor (this process), else the executor's ``workers`` (1 if it does not
    say).
    """
    if isinstance(executor, SerialExecutor):
        return 1
    return int(getattr(executor, "workers", 1) or 1)


def running_note(index: int, sampled: bool) -> str:
    """The progress bar's postfix while mission ``index`` runs in this process (serial).

    "sampling and running mission 3" (a missions file's: "running mission 3").
    """
    return f"{'sampling and running' if sampled else 'running'} mission {index}"


def first_note(executor: Executor, world: World, index: int, sampled: bool) -> str:
    """The progress bar's postfix once the first mission left, ``index``, is handed out.

    What comes before its result.

    Serial: :func:`running_note` with this process's start-up (its imports are done; its
    compiled kernels and, in a geographic world, land tiles are not). Otherwise the workers'
    start-up (imports too), then their first missions; the caller clears the note once the
    first :func:`startup_workers` results are in.
    """
    work = "land tiles, compiled kernels" if isinstance(world, SampledWorld) else "compiled kernels"
    if isinstance(executor, SerialExecutor):
        return f"{running_note(index, sampled)} (with start-up: {work})"
    n = startup_workers(executor)
    doing = "sampling and running" if sampled else "running"
    return (
        f"{n} worker{'s' if n > 1 else ''} starting up (imports, {work}), then {doing} "
        f"missions from {index}"
    )
