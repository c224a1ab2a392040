"""Eigenvalues of small symmetric matrices computed in one fixed order: the same bits on any CPU.

LAPACK's symmetric eigensolvers (``numpy.linalg.eigvalsh``) run on the BLAS kernels OpenBLAS
chooses for the CPU, so their last bits differ between machines (measured: 1.3e-15 relative on
lambda_2 of a fleet's graph; README, "Reproducible results"). :func:`kth_eigenvalue` computes
the k-th smallest eigenvalue with compiled loops whose every operation rounds as written (no
fastmath, no BLAS):

1. Householder tridiagonalisation, A = Q T Q^T. For column k, with x = A[k+1:, k],
   alpha = -sign(x_0) |x|, v = x - alpha e_1, beta = 2 / (v . v), p = beta A_22 v,
   w = p - (beta (v . p) / 2) v, the trailing block becomes A_22 - v w^T - w v^T and the
   sub-diagonal entry alpha (Golub & Van Loan, Alg. 8.3.1).
2. Bisection on T with Sturm counts: the number of eigenvalues below x is the number of
   negative pivots of T - x I = L D L^T, q_0 = d_0 - x, q_i = d_i - x - e_{i-1}^2 / q_{i-1}
   (a pivot smaller than ``pivmin`` in magnitude replaced by -pivmin, as LAPACK's dstebz).
   Starting from the Gershgorin interval, the interval [lo, hi] that holds the k-th
   eigenvalue (widened by eps ||T||_inf + pivmin) is halved until
   hi - lo <= 2 (eps max(|lo|, |hi|) + pivmin).

Both steps are backward stable, so the eigenvalue is as accurate as LAPACK's: within about
eps ||A|| (the tests hold it to 1e-13 ||A|| against scipy, and to the closed forms of paths,
cycles and complete graphs). The cost is O(n^3) like LAPACK's; for n = 30 about 20 us.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["kth_eigenvalue"]

_EPS = np.finfo(np.float64).eps
_TINY = np.finfo(np.float64).tiny


@njit(cache=True)
def _tridiagonal(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    """Diagonal d (n,) and sub-diagonal e (n - 1,) of T = Q^T A Q; ``a`` is overwritten."""
    n = a.shape[0]
    d = np.empty(n)
    e = np.zeros(max(n - 1, 0))
    v = np.empty(n)
    p = np.empty(n)
    for k in range(n - 2):
        m = n - k - 1  # length of x = a[k+1:, k]
        norm2 = 0.0
        for i in range(m):
            norm2 += a[k + 1 + i, k] * a[k + 1 + i, k]
        d[k] = a[k, k]
        if norm2 == 0.0:
            e[k] = 0.0
            continue
        alpha = np.sqrt(norm2)
        if a[k + 1, k] > 0.0:
            alpha = -alpha
        for i in range(m):
            v[i] = a[k + 1 + i, k]
        v[0] -= alpha
        vv = 0.0
        for i in range(m):
            vv += v[i] * v[i]
        e[k] = alpha
        if vv == 0.0:
            continue
        beta = 2.0 / vv
        vp = 0.0
        for i in range(m):  # p = beta A22 v
            s = 0.0
            for j in range(m):
                s += a[k + 1 + i, k + 1 + j] * v[j]
            p[i] = beta * s
            vp += v[i] * p[i]
        half = 0.5 * beta * vp
        for i in range(m):  # w = p - half v, stored in p
            p[i] -= half * v[i]
        for i in range(m):
            for j in range(m):
                a[k + 1 + i, k + 1 + j] -= v[i] * p[j] + p[i] * v[j]
    if n >= 2:
        d[n - 2] = a[n - 2, n - 2]
        e[n - 2] = a[n - 1, n - 2]
    if n >= 1:
        d[n - 1] = a[n - 1, n - 1]
    return d, e


@njit(cache=True)
def _count_below(d: np.ndarray, e: np.ndarray, x: float, pivmin: float) -> int:  # pragma: no cover
    """Number of eigenvalues of the tridiagonal (d, e) below x (Sturm count)."""
    count = 0
    q = d[0] - x
    if abs(q) < pivmin:
        q = -pivmin
    if q < 0.0:
        count += 1
    for i in range(1, d.size):
        q = d[i] - x - e[i - 1] * e[i - 1] / q
        if abs(q) < pivmin:
            q = -pivmin
        if q < 0.0:
            count += 1
    return count


@njit(cache=True)
def _kth_of_tridiagonal(d: np.ndarray, e: np.ndarray, k: int) -> float:  # pragma: no cover
    """The k-th smallest (0-based) eigenvalue of the tridiagonal (d, e) by bisection."""
    n = d.size
    lo, hi, norm, emax2 = np.inf, -np.inf, 0.0, 0.0
    for i in range(n):
        r = (abs(e[i - 1]) if i > 0 else 0.0) + (abs(e[i]) if i < n - 1 else 0.0)
        lo = min(lo, d[i] - r)
        hi = max(hi, d[i] + r)
        norm = max(norm, abs(d[i]) + r)
    for i in range(n - 1):
        emax2 = max(emax2, e[i] * e[i])
    pivmin = _TINY * max(emax2, 1.0)
    width = _EPS * norm + pivmin
    lo -= width
    hi += width
    while True:
        mid = 0.5 * (lo + hi)
        if hi - lo <= 2.0 * (_EPS * max(abs(lo), abs(hi)) + pivmin) or mid <= lo or mid >= hi:
            return mid
        if _count_below(d, e, mid, pivmin) > k:
            hi = mid
        else:
            lo = mid


@njit(cache=True)
def _kth_of_stack(stack: np.ndarray, k: int) -> np.ndarray:  # pragma: no cover
    out = np.empty(stack.shape[0])
    for t in range(stack.shape[0]):
        d, e = _tridiagonal(stack[t].copy())
        out[t] = _kth_of_tridiagonal(d, e, k)
    return out


def kth_eigenvalue(a: np.ndarray, k: int) -> float | np.ndarray:
    """The k-th smallest eigenvalue (k = 0 the smallest) of symmetric matrices (..., n, n).

    Only the lower triangle is read. The same bits on every CPU (module docstring), within
    about eps ||A|| of the exact eigenvalue.

    Returns
    -------
    float for one matrix, array (...,) for a stack.
    """
    a = np.asarray(a, dtype=np.float64)
    if a.ndim < 2 or a.shape[-1] != a.shape[-2]:
        raise ValueError(f"a: need square matrices (..., n, n), got shape {a.shape}")
    n = a.shape[-1]
    if not 0 <= k < n:
        raise ValueError(f"k: must lie in [0, {n}) for {n} x {n} matrices, got {k}")
    if not np.all(np.isfinite(a)):
        raise ValueError("a: must be finite")
    lower = np.tril(a)
    sym = lower + np.swapaxes(np.tril(a, -1), -1, -2)  # symmetric from the lower triangle
    flat = np.ascontiguousarray(sym.reshape(-1, n, n))
    out = _kth_of_stack(flat, k).reshape(a.shape[:-2])
    return float(out) if out.ndim == 0 else out
