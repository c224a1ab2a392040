"""Elementwise maths with the same bits on every CPU: numpy-style ufuncs over the C library.

numpy has SIMD versions of ``exp``, ``log``, ``arctan2``, ``power`` (non-trivial exponents),
``expm1``, ``log1p``, ``arcsin`` and ``cosh`` for AVX-512 CPUs, chosen when numpy is imported;
their last bits differ from the loops other CPUs run (measured with
``NPY_DISABLE_CPU_FEATURES``; README, "Reproducible results"). Through the synthetic ocean's
forecasts (stored as float32) such a bit moves whole trajectories. The ufuncs here are
compiled by numba around the C library's scalar functions (``math.exp`` and so on: glibc's,
the same on every x86-64 CPU with FMA), so they round alike everywhere. numpy's ``sin``,
``cos``, ``tanh``, ``sqrt``, ``hypot``, ``logaddexp``, complex ``exp`` and ``abs`` measured
the same bits with and without AVX-512 and stay numpy's.

Each function broadcasts like its numpy namesake and returns float64.
"""

from __future__ import annotations

import math

from numba import vectorize

__all__ = ["arcsin", "arctan2", "cosh", "exp", "log", "power"]


@vectorize(["float64(float64)"], cache=True)
def exp(x):  # pragma: no cover - compiled
    """e^x."""
    return math.exp(x)


@vectorize(["float64(float64)"], cache=True)
def log(x):  # pragma: no cover - compiled
    """Ln x (NaN below 0, -inf at 0, as numpy)."""
    if x < 0.0:
        return math.nan
    if x == 0.0:
        return -math.inf
    return math.log(x)


@vectorize(["float64(float64, float64)"], cache=True)
def arctan2(y, x):  # pragma: no cover - compiled
    """The angle of (x, y) in (-pi, pi]."""
    return math.atan2(y, x)


@vectorize(["float64(float64, float64)"], cache=True)
def power(x, y):  # pragma: no cover - compiled
    """x^y (C's ``pow``: NaN for a negative x and a non-integer y)."""
    if x < 0.0 and y != math.floor(y):
        return math.nan
    return math.pow(x, y)


@vectorize(["float64(float64)"], cache=True)
def arcsin(x):  # pragma: no cover - compiled
    """The angle in [-pi/2, pi/2] whose sine is x (NaN outside [-1, 1])."""
    if abs(x) > 1.0:
        return math.nan
    return math.asin(x)


@vectorize(["float64(float64)"], cache=True)
def cosh(x):  # pragma: no cover - compiled
    """(e^x + e^-x) / 2."""
    return math.cosh(x)
