"""A small study whose rows are committed, so that a refactoring can prove it changed nothing.

Every filter of the registry, both settings, a few missions: the rows of :func:`study_rows`
(all columns but the wall-clock ones) are compared with ``tests/data/regression_<world>.csv``,
written once from the code before a restructuring::

    python tests/regression_study.py --world double-gyre --check   # or --write
    python tests/regression_study.py --world gulf --check

``tests/test_regression_study.py`` runs the double-gyre check in CI (the Gulf one is marked
slow: it builds the land mask and samples missions with HJ solves).
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from safeswarm.experiment import FilterSpec, PlannerSpec, StudySpec, WorldSpec, run_study
from safeswarm.experiment.rundir import TIMING_COLUMNS

DATA = Path(__file__).parent / "data"
FILTER_NAMES = ("passthrough", "reactive", "lisic", "cbf", "mpc")
#: Every filter as the rows were written: RC with its potential weighted k1 U_max (issue 16
#: made the original's k1 / U_max the default).
FILTERS = tuple(
    FilterSpec(name, (("weighting", "u_max"),) if name == "reactive" else ())
    for name in FILTER_NAMES
)

#: The studies by world. The double-gyre fleets start 6 km apart (close to R_com) with a
#: daily-issued forecast, so that the optimising filters solve, not only skip. The Gulf study
#: keeps the behaviour its rows were written with (issue 16 changed the defaults): lattice
#: fleets and the data box of +-2 degrees around the target. Both extrapolate the HJ values
#: at the grid's edge and keep the scheme's order next to obstacles (issue 16 made the edge
#: a wall and the differences next to obstacles first order by default).
SPECS: dict[str, StudySpec] = {
    "double-gyre": StudySpec(
        world=WorldSpec("double-gyre", (("daily_forecasts", True), ("spacing", 6000.0))),
        filters=FILTERS,
        n_missions=2,
        n_agents=6,
        hours=30.0,
        seed=3,
        planner=PlannerSpec(dx=5000.0, boundary="extrapolate", near_obstacles="scheme"),
    ),
    "gulf": StudySpec(
        world=WorldSpec("gulf", (("fleet", "lattice"), ("box", "target"))),
        filters=FILTERS,
        n_missions=2,
        n_agents=8,
        hours=24.0,
        seed=1,
        planner=PlannerSpec(boundary="extrapolate", near_obstacles="scheme"),
    ),
}


def reference_path(world: str) -> Path:
    return DATA / f"regression_{world}.csv"


def study_rows(world: str) -> pd.DataFrame:
    """The rows of the world's study (timing columns dropped), sorted by their keys."""
    with tempfile.TemporaryDirectory() as tmp:
        results = run_study(SPECS[world], Path(tmp) / "run", progress=False)
    rows = results.drop(columns=[c for c in TIMING_COLUMNS if c in results])
    return rows.sort_values(["mission", "setting", "filter"]).reset_index(drop=True)


def read_reference(world: str) -> pd.DataFrame:
    """The committed rows (floats read back exactly)."""
    return pd.read_csv(reference_path(world), keep_default_na=False)


#: Relative tolerance on the floats of the reference rows: between emulated CPUs every column
#: is bit-identical but the notebooks' lambda_2 (LAPACK), which moves by up to 8.9e-16
#: (``benchmarks/results/reproducibility_*.json``; ``tests/test_regression_study.py``).
RTOL = 1e-12
#: The C library the reference rows were computed with (this project's machines).
REFERENCE_LIBC = ("glibc", "2.36")
#: The tolerance under another C library: its maths' last bits grow along a study, measured
#: up to 1.1e-4 relative (mean_interference, Gulf, the C library's non-FMA maths standing
#: for another version), times 10.
OTHER_LIBC_RTOL = 1e-3


def reference_rtol() -> float:
    """:data:`RTOL` with the reference's C library, else :data:`OTHER_LIBC_RTOL`."""
    return RTOL if platform.libc_ver() == REFERENCE_LIBC else OTHER_LIBC_RTOL


def differences(now: pd.DataFrame, reference: pd.DataFrame, rtol: float = RTOL) -> list[str]:
    """What differs between two row tables: columns, keys, then values column by column.

    Floats must agree to ``rtol`` relative (0: bit for bit); everything else (booleans,
    counts, statuses, messages) exactly. NaN equals NaN.
    """
    out = []
    if list(now.columns) != list(reference.columns):
        out.append(f"columns differ: {list(now.columns)} vs {list(reference.columns)}")
        return out
    if len(now) != len(reference):
        return [f"{len(now)} rows vs {len(reference)} in the reference"]
    for col in now.columns:
        a, b = now[col], reference[col]
        if pd.api.types.is_float_dtype(a) or pd.api.types.is_float_dtype(b):
            x, y = a.astype(float).to_numpy(), b.astype(float).to_numpy()
            close = np.abs(x - y) <= rtol * np.abs(y)
            same = (x == y) | close | (np.isnan(x) & np.isnan(y))
        else:
            same = a.astype(str).to_numpy() == b.astype(str).to_numpy()
        for i in np.flatnonzero(~same):
            key = tuple(now.loc[i, ["mission", "setting", "filter"]])
            out.append(f"{key} {col}: {a.iloc[i]!r} vs reference {b.iloc[i]!r}")
    return out


def _as_written(rows: pd.DataFrame) -> pd.DataFrame:
    """The rows as the CSV round trip gives them back (booleans and NA as text)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "rows.csv"
        rows.to_csv(path, index=False)
        return pd.read_csv(path, keep_default_na=False)


def rows_in_subprocess(world: str, env: Mapping[str, str], cache_dir: Path) -> pd.DataFrame:
    """The world's rows computed by a fresh interpreter under extra ``env`` (passed back
    bit for bit in Parquet).

    ``env`` selects the machine-dependent code paths: ``NUMBA_CPU_NAME`` (the instructions
    numba compiles for), ``OPENBLAS_CORETYPE`` (OpenBLAS's kernels), ``NPY_DISABLE_CPU_FEATURES``
    (numpy's SIMD loops). The numba cache is ``cache_dir``, so that an empty one compiles every
    kernel afresh as on a new machine.
    """
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "rows.parquet"
        full = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir), **env}
        command = [sys.executable, __file__, "--world", world, "--save", str(out)]
        done = subprocess.run(command, env=full, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"the study under {dict(env)} failed:\n{done.stderr[-3000:]}")
        return pd.read_parquet(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", choices=sorted(SPECS), default="double-gyre")
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", action="store_true", help="write the reference rows")
    mode.add_argument("--check", action="store_true", help="compare with the reference rows")
    mode.add_argument("--save", type=Path, metavar="PARQUET", help="write the rows (Parquet)")
    args = parser.parse_args(argv)
    rows = study_rows(args.world)
    if args.save:
        rows.to_parquet(args.save, index=False)
        return 0
    if args.write:
        DATA.mkdir(exist_ok=True)
        rows.to_csv(reference_path(args.world), index=False)
        print(f"wrote {len(rows)} rows to {reference_path(args.world)}")
        return 0
    diff = differences(_as_written(rows), read_reference(args.world), reference_rtol())
    print("\n".join(diff) if diff else f"{len(rows)} rows identical to the reference")
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())
