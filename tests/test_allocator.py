"""keep_freed_memory: freed blocks are reused, not faulted in again (a fresh process each)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from safeswarm.experiment import DaskExecutor, ProcessExecutor

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc mallopt")

# A fresh process that keeps freed memory or not, then counts the faults of _worker_faults.
_ROUNDS = textwrap.dedent(
    f"""
    import sys
    sys.path.insert(0, {str(Path(__file__).parent)!r})
    from safeswarm.experiment.allocator import keep_freed_memory
    from test_allocator import _worker_faults
    applied = keep_freed_memory() if sys.argv[1] == "keep" else None
    print(applied, _worker_faults(None))
    """
)


def _faults(mode: str) -> tuple[str, int]:
    out = subprocess.run([sys.executable, "-c", _ROUNDS, mode], capture_output=True,
                         text=True, check=True).stdout.split()  # fmt: skip
    return out[0], int(out[1])


def test_freed_blocks_are_reused_without_page_faults():
    applied, kept = _faults("keep")
    if applied != "True":
        pytest.skip("this C library has no working mallopt (not glibc)")
    _, default = _faults("default")
    if default < 1000:
        pytest.skip(f"the default allocator already reused the blocks ({default} faults)")
    # 4 rounds x 160 MB = 40 000 pages that the default allocator faults in again
    assert kept < 200, (kept, default)


def test_values_are_unchanged():
    """Where memory comes from changes no number (nothing reads memory it did not write): a
    process that keeps freed memory computes the synthetic hindcast bit for bit as one that
    does not."""
    script = textwrap.dedent(
        """
        import hashlib, sys
        import numpy as np
        from safeswarm.experiment.allocator import keep_freed_memory
        if sys.argv[1] == "keep":
            keep_freed_memory()
        from safeswarm.ocean.synthetic import SyntheticGulf
        ds = SyntheticGulf(seed=0).hindcast((-88.0, -86.0, 24.0, 25.5), "2022-03-01", "2022-03-02")
        print(hashlib.sha256(np.ascontiguousarray(ds.water_u.values).tobytes()).hexdigest())
        """
    )
    runs = [
        subprocess.run(
            [sys.executable, "-c", script, mode], capture_output=True, text=True, check=True
        ).stdout
        for mode in ("keep", "default")
    ]
    assert runs[0] == runs[1]


def _worker_faults(_task) -> int:
    """The page faults of four rounds of eight 20 MB temporaries (as the synthetic ocean
    makes them) after a first round that faults everything in."""
    import resource

    import numpy as np

    def one_round() -> float:
        arrays = [np.ones(2_500_000) * k for k in range(8)]  # all alive, then all freed
        return sum(float(a[-1]) for a in arrays)

    # this thread's faults only: a Dask worker's other threads (comms, heartbeats) fault too,
    # more so on a loaded machine, and would blur the count
    one_round()
    before = resource.getrusage(resource.RUSAGE_THREAD).ru_minflt
    for _ in range(4):
        one_round()
    return resource.getrusage(resource.RUSAGE_THREAD).ru_minflt - before


def test_process_workers_keep_freed_memory_unless_told_not_to():
    (kept,) = ProcessExecutor(1, keep_freed_memory=True).run(_worker_faults, [0])
    (returned,) = ProcessExecutor(1, keep_freed_memory=False).run(_worker_faults, [0])
    if returned < 1000:
        pytest.skip(f"the default allocator already reused the blocks ({returned} faults)")
    assert kept < 200 < returned, (kept, returned)


def test_dask_workers_fault_less_when_keeping_freed_memory():
    """Dask runs a task in a worker thread, whose malloc arena the setting reaches only in
    part (its heaps are mapped apart from the main one): fewer faults, not none."""
    (kept,) = DaskExecutor("local", 1, keep_freed_memory=True).run(_worker_faults, [0])
    (returned,) = DaskExecutor("local", 1, keep_freed_memory=False).run(_worker_faults, [0])
    assert 2 * kept < returned, (kept, returned)
