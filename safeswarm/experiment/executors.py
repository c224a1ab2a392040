"""Executors: where the missions of a study run. One task per mission, results as they finish.

Every executor runs the same pure top-level function on the same tasks, so the results do
not depend on the executor (each mission seeds its own generators). Tasks are drawn from an
iterable as they are needed: :class:`ProcessExecutor` and :class:`DaskExecutor` keep a
bounded window of tasks in flight (:attr:`~ProcessExecutor.window`, twice the workers by
default) and top it up as results arrive, so a study of any size holds a few tasks in
memory. A worker process that dies mid-task has its mission rerun: :class:`ProcessExecutor`
restarts its pool on ``BrokenProcessPool`` (up to ``max_restarts`` times), Dask reschedules
the tasks of a lost worker by itself (up to ``distributed.scheduler.allowed-failures``) and
``retries`` reruns tasks that raised. The workers of a :class:`ProcessExecutor` end with
the process that started them, even when it is killed (``kill -9``), and share the cores:
each limits its numba and BLAS thread pools to ``cores // workers`` threads (at least one),
so that W workers do not start W x cores threads that contend for the cores (numba's and
OpenBLAS's idle threads spin; on 2 cores with 2 workers the limit cut the CPU time of a
Gulf study by a fifth). Results do not depend on the thread count. Process and Dask
workers keep freed memory for reuse (:mod:`~safeswarm.experiment.allocator`: a Gulf study
took 8 % less CPU time and 60 % fewer page faults on the development machine).
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from itertools import islice
from typing import Any, Generic, Protocol, TypeVar

from safeswarm.experiment.allocator import keep_freed_memory

__all__ = ["DaskExecutor", "Executor", "ProcessExecutor", "SerialExecutor", "make_executor"]

T = TypeVar("T")
R = TypeVar("R")

#: ``prctl`` option: the signal a process gets when the thread that started it ends.
_PR_SET_PDEATHSIG = 1
#: How often [s] a worker checks that the process that started it is still there.
_PARENT_POLL_SECONDS = 0.5
#: Longest [s] the main thread waits for a result before it wakes: Linux may hand Ctrl-C's
#: SIGINT to any thread of the process (the pool's own threads too), and Python raises
#: KeyboardInterrupt only when the main thread next runs, which a wait without a timeout on a
#: lock need not let it do until a result comes.
_WAKE_SECONDS = 0.25


class Executor(Protocol):
    """Runs ``fn`` on every task and yields the results in completion order.

    ``tasks`` is any iterable, drawn from as tasks are started (it may be a generator).
    """

    def run(self, fn: Callable[[T], R], tasks: Iterable[T]) -> Iterator[R]:
        """Run ``fn`` on every task of ``tasks``; the results in completion order."""
        ...


class SerialExecutor:
    """In this process, one task after the other (in order)."""

    def run(self, fn: Callable[[T], R], tasks: Iterable[T]) -> Iterator[R]:
        """Run ``fn`` on each task in turn, here; the results in task order."""
        for task in tasks:
            yield fn(task)


def _watch_parent(parent: int) -> None:
    """Poll ``os.getppid()`` and end this process once it is no longer ``parent``."""
    while os.getppid() == parent:
        time.sleep(_PARENT_POLL_SECONDS)
    os._exit(1)


def _exit_on_interrupt(signum: int, frame: object) -> None:
    """SIGINT in a worker: end at once and quietly (the parent reports the interruption)."""
    os._exit(128 + signum)


def _init_worker(parent: int, threads: int, keep_memory: bool) -> None:
    """Pool initializer: limit threads, keep freed memory, end with the parent.

    Limit this worker's thread pools to ``threads``, with ``keep_memory`` make its malloc keep freed
    memory (:func:`~safeswarm.experiment.allocator.keep_freed_memory`), and make it end with its
    parent (:func:`_exit_with_parent`). Ctrl-C, which a terminal sends to every process of the
    command, ends a worker without a traceback (:func:`_exit_on_interrupt`); what it had not
    written is run again on resume, and the run store's files are written atomically.
    """
    signal.signal(signal.SIGINT, _exit_on_interrupt)
    import numba
    from threadpoolctl import threadpool_limits

    most = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]  # set at import
    numba.set_num_threads(min(threads, most))
    threadpool_limits(threads)  # BLAS and OpenMP pools, for the life of the worker
    if keep_memory:
        keep_freed_memory()
    _exit_with_parent(parent)


class _KeepingFreedMemory(Generic[T, R]):
    """``fn`` run after :func:`~safeswarm.experiment.allocator.keep_freed_memory`.

    Picklable: Dask workers, which a nanny starts with malloc trimming aggressively, get it per
    task.
    """

    def __init__(self, fn: Callable[[T], R]) -> None:
        self.fn = fn

    def __call__(self, task: T) -> R:
        keep_freed_memory()
        return self.fn(task)


def _exit_with_parent(parent: int) -> None:
    """Make this worker end when its parent process ``parent`` ends.

    On Linux the kernel sends SIGKILL when the parent's thread that started the worker
    ends (``prctl(PR_SET_PDEATHSIG)``; :class:`ProcessExecutor` starts workers from the
    thread that consumes its results, which lives as long as the pool). Everywhere, a
    daemon thread polls ``os.getppid()`` and exits the process once the parent is gone
    (a worker is then reparented), which also covers a parent that died before the
    ``prctl`` call.
    """
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
            err = ctypes.get_errno()  # the polling thread below still ends the worker
            print(f"safeswarm worker: prctl(PR_SET_PDEATHSIG) failed: {os.strerror(err)}",
                  file=sys.stderr)  # fmt: skip
    if os.getppid() != parent:
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                     name="safeswarm-exit-with-parent").start()  # fmt: skip


class ProcessExecutor:
    """Local worker processes (``spawn``), one task per mission.

    Parameters
    ----------
    workers : int, optional
        Number of processes (default: all cores, ``os.cpu_count()``).
    max_restarts : int
        How often a broken pool (a worker killed mid-task) is replaced and its unfinished
        tasks resubmitted before giving up with ``RuntimeError``.
    window : int, optional
        Most tasks submitted and not yet returned (default: twice ``workers``).
    threads : int, optional
        numba and BLAS threads per worker (default: ``os.cpu_count() // workers``, at least
        1).
    keep_freed_memory : bool
        Whether the workers' malloc keeps freed memory for reuse (default;
        :mod:`~safeswarm.experiment.allocator`). False returns it to the system as the C
        library's defaults do: slower where page faults are dear, and a worker's resident
        set falls between missions.
    """

    def __init__(
        self,
        workers: int | None = None,
        max_restarts: int = 3,
        window: int | None = None,
        threads: int | None = None,
        keep_freed_memory: bool = True,
    ) -> None:
        self.workers = workers or os.cpu_count() or 1
        if self.workers < 1:
            raise ValueError(f"workers: must be >= 1, got {workers!r}")
        self.threads = threads or max(1, (os.cpu_count() or 1) // self.workers)
        if self.threads < 1:
            raise ValueError(f"threads: must be >= 1, got {threads!r}")
        self.max_restarts = max_restarts
        self.keep_freed_memory = keep_freed_memory
        self.window = window or 2 * self.workers
        if self.window < 1:
            raise ValueError(f"window: must be >= 1, got {window!r}")

    def run(self, fn: Callable[[T], R], tasks: Iterable[T]) -> Iterator[R]:
        """Run ``fn`` on the tasks in the process pool; the results as they finish."""
        source = iter(tasks)
        retry: list[T] = []  # tasks in flight when a pool broke: submitted first
        restarts = 0
        context = multiprocessing.get_context("spawn")
        while True:
            pool = ProcessPoolExecutor(
                self.workers,
                mp_context=context,
                initializer=_init_worker,
                initargs=(os.getpid(), self.threads, self.keep_freed_memory),
            )
            running: dict[Future, T] = {}
            try:
                self._top_up(pool, fn, running, retry, source)
                while running:
                    done, _ = wait(running, timeout=_WAKE_SECONDS, return_when=FIRST_COMPLETED)
                    for future in done:
                        result = future.result()  # BrokenProcessPool: handled below
                        del running[future]
                        self._top_up(pool, fn, running, retry, source)
                        yield result
                return  # every task done
            except BrokenProcessPool as err:
                restarts += 1
                if restarts > self.max_restarts:
                    raise RuntimeError(
                        f"worker processes died {restarts} times; "
                        f"{len(running) + len(retry)} tasks unfinished"
                    ) from err
                for future, task in running.items():  # keep what finished before the break
                    if future.done() and not future.cancelled() and future.exception() is None:
                        yield future.result()
                    else:
                        retry.append(task)
            finally:
                pool.shutdown(wait=True, cancel_futures=True)

    def _top_up(
        self,
        pool: ProcessPoolExecutor,
        fn: Callable[[T], R],
        running: dict[Future, T],
        retry: list[T],
        source: Iterator[T],
    ) -> None:
        """Submit tasks (those to retry first, then new ones) until :attr:`window` run."""
        while len(running) < self.window:
            if retry:
                task = retry.pop()
            else:
                try:
                    task = next(source)
                except StopIteration:
                    return
            try:
                running[pool.submit(fn, task)] = task
            except BrokenProcessPool:
                retry.append(task)
                raise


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
    window : int, optional
        Most tasks submitted and not yet returned (default: twice the cluster's threads,
        or of ``workers`` if more).
    keep_freed_memory : bool
        Whether each task first makes its worker's malloc keep freed memory (default;
        :mod:`~safeswarm.experiment.allocator`; in part only, since Dask runs tasks in
        worker threads); never in a threaded local cluster, which runs in this process.
    """

    def __init__(
        self,
        address: str = "local",
        workers: int | None = None,
        processes: bool = True,
        retries: int = 2,
        window: int | None = None,
        keep_freed_memory: bool = True,
    ) -> None:
        self.address = address
        self.keep_freed_memory = keep_freed_memory
        self.workers = workers or os.cpu_count() or 1
        self.processes = processes
        self.retries = retries
        self.window = window

    def run(self, fn: Callable[[T], R], tasks: Iterable[T]) -> Iterator[R]:
        """Run ``fn`` on the tasks on the Dask cluster; the results as they finish."""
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
            window = self.window or 2 * max(sum(client.nthreads().values()), self.workers)
            source = iter(tasks)
            in_here = cluster is not None and not self.processes  # the caller's process
            task_fn = _KeepingFreedMemory(fn) if self.keep_freed_memory and not in_here else fn

            def submit(task: T) -> Any:  # a dask Future
                return client.submit(task_fn, task, retries=self.retries, pure=False)

            futures = dask_completed([submit(task) for task in islice(source, window)])
            for future in futures:
                result = future.result()
                future.release()
                for task in islice(source, 1):  # top up: one task in for each result out
                    futures.add(submit(task))
                yield result
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def make_executor(workers: int | None = None, dask: str | None = None) -> Executor:
    """The executor for command-line options.

    Dask if ``dask`` is given, serial for one worker, else a process pool of ``workers`` (default:
    all cores).
    """
    if dask:
        return DaskExecutor(dask, workers)
    if workers is not None and workers < 1:
        raise ValueError(f"--workers: must be >= 1, got {workers}")
    if (workers or os.cpu_count() or 1) == 1:
        return SerialExecutor()
    return ProcessExecutor(workers)
