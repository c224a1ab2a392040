"""Executors: where the missions of a study run. One task per mission, results as they finish.

Every executor runs the same pure top-level function on the same tasks, so the results do
not depend on the executor (each mission seeds its own generators). A worker process that
dies mid-task has its mission rerun: :class:`ProcessExecutor` restarts its pool on
``BrokenProcessPool`` (up to ``max_restarts`` times), Dask reschedules the tasks of a lost
worker by itself (up to ``distributed.scheduler.allowed-failures``) and ``retries`` reruns
tasks that raised.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Protocol, TypeVar

__all__ = ["DaskExecutor", "Executor", "ProcessExecutor", "SerialExecutor", "make_executor"]

T = TypeVar("T")
R = TypeVar("R")


class Executor(Protocol):
    """Runs ``fn`` on every task and yields the results in completion order."""

    def run(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[R]: ...


class SerialExecutor:
    """In this process, one task after the other (in order)."""

    def run(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[R]:
        for task in tasks:
            yield fn(task)


class ProcessExecutor:
    """Local worker processes (``spawn``), one task per mission.

    Parameters
    ----------
    workers : int, optional
        Number of processes (default: all cores, ``os.cpu_count()``).
    max_restarts : int
        How often a broken pool (a worker killed mid-task) is replaced and its unfinished
        tasks resubmitted before giving up with ``RuntimeError``.
    """

    def __init__(self, workers: int | None = None, max_restarts: int = 3) -> None:
        self.workers = workers or os.cpu_count() or 1
        if self.workers < 1:
            raise ValueError(f"workers: must be >= 1, got {workers!r}")
        self.max_restarts = max_restarts

    def run(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[R]:
        pending = dict(enumerate(tasks))
        restarts = 0
        context = multiprocessing.get_context("spawn")
        while pending:
            pool = ProcessPoolExecutor(min(self.workers, len(pending)), mp_context=context)
            futures: dict[Future, int] = {pool.submit(fn, t): k for k, t in pending.items()}
            try:
                for future in as_completed(futures):
                    result = future.result()
                    del pending[futures[future]]
                    yield result
            except BrokenProcessPool as err:
                restarts += 1
                if restarts > self.max_restarts:
                    raise RuntimeError(
                        f"worker processes died {restarts} times; {len(pending)} tasks unfinished"
                    ) from err
                for future, key in futures.items():  # keep what finished before the break
                    if key in pending and future.done() and future.exception() is None:
                        del pending[key]
                        yield future.result()
            finally:
                pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor:
    """Dask distributed: a scheduler at ``address``, or a fresh LocalCluster for "local".

    Parameters
    ----------
    address : str
        Scheduler address ("tcp://host:8786") or "local".
    workers : int, optional
        Workers of the local cluster (default: all cores), one thread each.
    processes : bool
        Local cluster with worker processes (default) or threads in this process.
    retries : int
        Reruns of a task that raised (a lost worker's tasks are rescheduled by Dask).
    """

    def __init__(
        self,
        address: str = "local",
        workers: int | None = None,
        processes: bool = True,
        retries: int = 2,
    ) -> None:
        self.address = address
        self.workers = workers or os.cpu_count() or 1
        self.processes = processes
        self.retries = retries

    def run(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[R]:
        from dask.distributed import Client, LocalCluster
        from dask.distributed import as_completed as dask_completed

        cluster = None
        if self.address == "local":
            cluster = LocalCluster(
                n_workers=self.workers, threads_per_worker=1, processes=self.processes,
                dashboard_address=None,
            )  # fmt: skip
        client = Client(cluster if cluster is not None else self.address)
        try:
            futures = client.map(fn, list(tasks), retries=self.retries, pure=False)
            for future in dask_completed(futures):
                yield future.result()
                future.release()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def make_executor(workers: int | None = None, dask: str | None = None) -> Executor:
    """The executor for command-line options: Dask if ``dask`` is given, serial for one
    worker, else a process pool of ``workers`` (default: all cores)."""
    if dask:
        return DaskExecutor(dask, workers)
    if workers is not None and workers < 1:
        raise ValueError(f"--workers: must be >= 1, got {workers}")
    if (workers or os.cpu_count() or 1) == 1:
        return SerialExecutor()
    return ProcessExecutor(workers)
