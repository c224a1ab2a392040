"""Behaviour is unchanged, and the same on any CPU: a small study's rows equal the committed
reference rows, and a fresh interpreter under another CPU's code paths gives the same bits.

The reference (``tests/data/regression_*.csv``) is written by ``tests/regression_study.py
--write``. How far rows move between machines was measured with
``benchmarks/bench_reproducibility.py`` (``benchmarks/results/reproducibility_*.json``, README
"Reproducible results"): under numba's generic target, OpenBLAS's Haswell, Sandybridge and
SkylakeX kernels and numpy without AVX-512, every row of both worlds is bit-identical but the
notebooks' lambda_2 (LAPACK), which moves by up to 8.9e-16 relative. The floats of the
reference are therefore held to ``RTOL`` = 1e-12; booleans, counts and statuses exactly.
Under another C library (its maths' last bits differ; measured with glibc's non-FMA maths)
the Gulf's floats moved by up to 1.1e-4 relative and no boolean flipped, so there the floats
are held to ``OTHER_LIBC_RTOL`` = 1e-3.
"""

import tempfile
from pathlib import Path

import numpy as np
import pytest
from regression_study import (
    _as_written,
    differences,
    read_reference,
    reference_rtol,
    rows_in_subprocess,
    study_rows,
)

from safeswarm.experiment.provenance import collect_provenance

#: numpy's SIMD targets switched off to run as a CPU without AVX-512 does.
NO_AVX512 = "X86_V4 AVX512_ICL AVX512_SPR"
#: The column computed by LAPACK through OpenBLAS: the notebooks' lambda_2 is defined by
#: LAPACK's rounding (``np.unique`` of ``np.linalg.eigvals``), so its last bits follow the
#: kernels OpenBLAS chose for the CPU.
LAPACK_COLUMNS = ("paper_code_lambda2_min",)


def _other_cpu_env() -> dict[str, str]:
    """Another CPU's code paths: numba compiling for a generic x86-64, OpenBLAS's Sandybridge
    kernels (AVX, no FMA) and, where this CPU has AVX-512, numpy's loops without it."""
    env = {"NUMBA_CPU_NAME": "generic", "OPENBLAS_CORETYPE": "Sandybridge"}
    if "X86_V4" in collect_provenance()["numpy_simd"]:
        env["NPY_DISABLE_CPU_FEATURES"] = NO_AVX512
    return env


@pytest.fixture(scope="module")
def double_gyre_rows():
    return study_rows("double-gyre")


def test_double_gyre_rows_equal_the_reference(double_gyre_rows):
    reference = read_reference("double-gyre")
    diff = differences(_as_written(double_gyre_rows), reference, reference_rtol())
    assert not diff, "\n".join(diff[:20])


@pytest.mark.slow
def test_gulf_rows_equal_the_reference():
    diff = differences(_as_written(study_rows("gulf")), read_reference("gulf"), reference_rtol())
    assert not diff, "\n".join(diff[:20])


def test_another_cpu_gives_the_same_bits(double_gyre_rows):
    """A fresh interpreter with an empty numba cache under another CPU's code paths: every
    cell equal bit for bit but the notebooks' LAPACK lambda_2, which stays within RTOL."""
    with tempfile.TemporaryDirectory() as cache:
        other = rows_in_subprocess("double-gyre", _other_cpu_env(), Path(cache))
    exact = [c for c in other.columns if c not in LAPACK_COLUMNS]
    assert differences(other[exact], double_gyre_rows[exact], rtol=0.0) == []
    assert differences(other, double_gyre_rows) == []


def test_the_comparison_sees_a_changed_value():
    reference = read_reference("double-gyre")
    changed = reference.copy()
    changed.loc[3, "min_pair_distance"] *= 1 + 1e-11
    diff = differences(changed, reference)
    assert len(diff) == 1 and "min_pair_distance" in diff[0]
    flipped = reference.copy()
    flipped.loc[3, "collision"] = not flipped.loc[3, "collision"]
    assert len(differences(flipped, reference)) == 1
    assert differences(reference, reference, rtol=0.0) == []
    nan = reference.copy()
    nan["lambda2_min"] = np.nan  # NaN equals NaN, and differs from a number
    assert differences(nan, nan, rtol=0.0) == []
    assert len(differences(nan, reference)) == len(reference)
