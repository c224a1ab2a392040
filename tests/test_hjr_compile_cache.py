"""The HJ stage kernels give the same bits freshly compiled and loaded from numba's cache.

numba compiles a ``parallel=True`` function differently in the process that compiles it and
in one that loads it from the cache (numba/numba#10617 measures the two run at different
speeds). The kernels are compiled without ``fastmath``, so no sum may be reassociated, and
the ``weno5-shared`` loop is branch-free (its cells next to obstacles are updated again in a
loop of their own; with the branch inside, the fresh and the cached code differed in the
last bits), so a study's values do not depend on whether its worker compiled the kernels or
found them cached.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

_SOLVE = textwrap.dedent(
    """
    import hashlib
    from safeswarm.hjr import Disk, Grid, HJSettings, solve
    from safeswarm.ocean import DoubleGyre
    W = 60_000.0
    grid = Grid.uniform(0.0, W, 0.0, W, 1000.0)
    for scheme in ("weno5", "weno5-shared", "eno2", "upwind1"):
        for boundary in ("obstacle", "extrapolate"):
            tube = solve(DoubleGyre(width=W), grid, Disk((W / 2, W / 2), 4000.0), 0.0,
                         6 * 3600.0, 0.1, HJSettings(scheme=scheme, boundary=boundary), n_out=3)
            digest = hashlib.sha256(tube.ds["value"].values.tobytes()).hexdigest()[:16]
            print(scheme, boundary, digest)
    """
)


@pytest.mark.slow
def test_default_schemes_equal_fresh_and_cached(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    command = [sys.executable, "-c", _SOLVE]
    # the first run compiles and writes the cache, the second loads it
    runs = [
        subprocess.run(command, env=env, capture_output=True, text=True, check=True).stdout
        for _ in range(2)
    ]
    assert any((tmp_path / "numba").rglob("*.nbc")), "the first run wrote no cache"
    assert runs[0] == runs[1]
