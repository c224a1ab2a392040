"""Executors: tasks drawn from an iterable only as they are needed (a bounded window in
flight), every result delivered, and worker processes that end with a killed parent."""

import os
import signal
import subprocess
import sys
import time
from itertools import count, islice
from pathlib import Path

import pytest

from safeswarm.experiment import DaskExecutor, ProcessExecutor, SerialExecutor
from safeswarm.filters import Observation, Passthrough

TESTS = Path(__file__).parent


def _counted(drawn: list[int], limit: int = 100):
    """Endless tasks 0, 1, 2, ...; each drawn is appended to ``drawn``; drawing more than
    ``limit`` is an error (an executor that lists its tasks first)."""
    for i in count():
        if len(drawn) >= limit:
            raise AssertionError(f"the executor drew more than {limit} tasks")
        drawn.append(i)
        yield i


@pytest.mark.parametrize(
    ("make", "window"),
    [
        (SerialExecutor, 0),
        (lambda: ProcessExecutor(2), 4),  # the default window: twice the workers
        (lambda: DaskExecutor("local", workers=2, processes=False), 4),
    ],
    ids=["serial", "process", "dask"],
)
def test_an_executor_draws_tasks_only_as_it_needs_them(make, window):
    drawn: list[int] = []
    results = make().run(abs, _counted(drawn))
    first = list(islice(results, 5))
    results.close()
    assert len(first) == 5 and set(first) <= set(drawn)
    assert 5 <= len(drawn) <= 5 + window


@pytest.mark.parametrize("window", [1, 3])
def test_a_process_pool_with_a_small_window_returns_every_result(window):
    tasks = (-i for i in range(12))  # a generator: no len(), drawn once
    results = ProcessExecutor(2, window=window).run(abs, tasks)
    assert sorted(results) == list(range(12))


def _thread_counts(_task) -> tuple[int, int]:
    """In a worker: numba's thread count and the largest BLAS/OpenMP pool."""
    import numba
    import numpy  # noqa: F401  (loads its BLAS)
    from threadpoolctl import threadpool_info

    return numba.get_num_threads(), max(pool["num_threads"] for pool in threadpool_info())


@pytest.mark.parametrize(("workers", "threads"), [(2, None), (2, 1), (1, 2)])
def test_process_workers_limit_their_thread_pools(workers, threads):
    expected = threads or max(1, (os.cpu_count() or 1) // workers)
    expected = min(expected, os.cpu_count() or 1)
    results = set(ProcessExecutor(workers, threads=threads).run(_thread_counts, range(2 * workers)))
    assert results == {(expected, expected)}


def test_process_executor_refuses_bad_thread_counts():
    with pytest.raises(ValueError, match="threads"):
        ProcessExecutor(2, threads=-1)


class SleepingFilter(Passthrough):
    """Writes its process id into ``pid_dir`` when a mission starts, then sleeps."""

    name = "sleeping"

    def __init__(self, pid_dir: str) -> None:
        self.pid_dir = pid_dir

    def reset(self, obs: Observation) -> None:
        Path(self.pid_dir, str(os.getpid())).touch()
        time.sleep(120)


STUDY = """
import sys
sys.path.insert(0, {tests!r})
from test_executors import SleepingFilter
from safeswarm.experiment import (FILTERS, FilterSpec, PlannerSpec, ProcessExecutor, StudySpec,
                                  WorldSpec, run_study)
spec = StudySpec(world=WorldSpec("double-gyre"), n_missions=2, n_agents=4, hours=2.0,
                 settings=("hc-hc",),
                 planner=PlannerSpec(dx=10_000.0, scheme="eno2"),
                 filters=(FilterSpec("sleeping", (("pid_dir", {pid_dir!r}),)),))
run_study(spec, {out!r}, filters={{**FILTERS, "sleeping": SleepingFilter}},
          executor=ProcessExecutor(2), progress=False)
"""


def _alive(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie (exited, not yet reaped)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


def _parent(pid: int) -> int:
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_end_with_a_study_killed_by_sigkill(tmp_path):
    pid_dir = tmp_path / "pids"
    pid_dir.mkdir()
    code = STUDY.format(tests=str(TESTS), pid_dir=str(pid_dir), out=str(tmp_path / "run"))
    main = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 180
        while len(workers := [int(p.name) for p in pid_dir.iterdir()]) < 2:
            assert main.poll() is None, main.stderr.read().decode()
            assert time.monotonic() < deadline, "the workers did not start"
            time.sleep(0.1)
        assert [_parent(pid) for pid in workers] == [main.pid, main.pid]
        main.kill()  # SIGKILL: no cleanup in the main process
        main.wait()
        deadline = time.monotonic() + 5
        while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not [pid for pid in workers if _alive(pid)], "workers outlived their study"
    finally:
        if main.poll() is None:
            main.kill()
            main.wait()
        for pid in workers:  # on failure: end the workers this test started
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
        main.stderr.close()
