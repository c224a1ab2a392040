"""One vessel's QP of the decentralised CBF-QP, solved exactly where it needs no slack.

Vessel i's QP (:class:`~safeswarm.filters.dcbf.DecentralisedCBF`), over its control u_i and
one slack per row,

    min  |u_i - u_perf,i|^2 + w sum_k s_k
    s.t. g_k . u_i + s_k >= beta_k,  s_k >= 0      (its rows, :mod:`~safeswarm.filters.dcbf_rows`)
         n_m . u_i <= U_max,i cos(pi / M)           (the inscribed M-gon of |u_i| <= U_max,i)

has 2 + R_i variables and 2 R_i + M rows (R_i at most two per neighbour). Without slack it is
a projection in the plane onto a polygon, whose optimum is its KKT point among the O(C^2)
candidates that one or two active constraints define (C = R_i + M); where that problem is
feasible and its row multipliers are at most w, that point with s = 0 is the slack
problem's unique optimum (:func:`solve_vessel_qp`). Only a vessel whose rows need slack calls
OSQP, on a problem set up afresh (no state between calls: a rerun repeats bit for bit).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import osqp
import scipy.sparse as sp
from numba import njit

__all__ = ["VesselSolution", "solve_vessel_qp"]

_KKT_TOL = 1e-12  # [m/s]: feasibility and multiplier sign of the exact solve's candidates


class VesselSolution(NamedTuple):
    """One vessel's QP solved (:func:`solve_vessel_qp`).

    Attributes
    ----------
    status : str
        ``"exact"`` (the optimum without slack, from its KKT conditions), OSQP's status
        text, or ``"invalid QP data (non-finite)"``.
    u : array (2,) or None
        u_i [m/s]; None where the solve failed (status neither ``"exact"`` nor ``"solved"``).
    slack : array (R,)
        s_k [m/s] (zeros for ``"exact"`` and on failure).
    iterations : int
        OSQP iterations (0 for ``"exact"``).
    """

    status: str
    u: np.ndarray | None
    slack: np.ndarray
    iterations: int


def _hard_optimum(
    normal: np.ndarray, bound: np.ndarray, u_perf: np.ndarray, side: float, normals: np.ndarray
) -> tuple[np.ndarray, float] | None:
    """The optimum of min |u - u_perf|^2 s.t. g_k . u >= beta_k, n_m . u <= c, or None.

    Returns (u, the largest multiplier of a barrier row there) when the problem is feasible.
    With every constraint written a_j . u >= e_j (a = g, e = beta for the rows; a = -n_m,
    e = -c for the polygon's sides), the optimum u* is the point whose KKT conditions hold,
    2 (u* - u_perf) = sum_j lambda_j a_j with lambda >= 0 on active constraints only, and in
    the plane the multipliers can be carried by at most two linearly independent constraints
    (Caratheodory's theorem for cones in R^2). So u* is one of the candidates u_perf, the
    projection of u_perf on each line a_j . u = e_j, or the intersection of two lines, and it
    is the one that is feasible (to 1e-12 m/s) with lambda >= -1e-12 (the nearest to u_perf,
    should rounding leave several): O(C^2) candidates of C constraints, each tested against
    all, compiled (:func:`_kkt_kernel`), products in a fixed order (no BLAS).
    """
    a = np.ascontiguousarray(np.vstack([normal, -normals]))
    e = np.concatenate([bound, np.full(normals.shape[0], -side)])
    found, ux, uy, lam = _kkt_kernel(a, e, bound.size, float(u_perf[0]), float(u_perf[1]))
    return (np.array([ux, uy]), lam) if found else None


@njit(cache=True)
def _holds(a, e, x, y):  # pragma: no cover - compiled
    """Whether a_j . (x, y) >= e_j - 1e-12 for every row j (products in a fixed order)."""
    for j in range(a.shape[0]):
        if a[j, 0] * x + a[j, 1] * y < e[j] - _KKT_TOL:
            return False
    return True


@njit(cache=True)
def _kkt_kernel(a, e, n_rows, px, py):  # pragma: no cover - compiled
    """The candidates of :func:`_hard_optimum` in turn: (found, u_x, u_y, largest row lambda).

    u_perf = (px, py) if feasible; else the feasible projections on one line with
    lambda_j = 2 (e_j - a_j . u_perf) / |a_j|^2 >= -1e-12, and the feasible intersections of
    two lines (|det| > 1e-12 |a_j| |a_l|) whose multipliers, from 2 (u - u_perf) =
    lambda_j a_j + lambda_l a_l, are >= -1e-12; the nearest to u_perf. Rows j < n_rows are
    barrier rows, the others the polygon's sides.
    """
    if _holds(a, e, px, py):
        return True, px, py, 0.0
    c = a.shape[0]
    found, best, bx, by, blam = False, np.inf, 0.0, 0.0, 0.0
    for j in range(c):
        n2 = a[j, 0] * a[j, 0] + a[j, 1] * a[j, 1]
        gap = e[j] - (a[j, 0] * px + a[j, 1] * py)
        lam = 2.0 * gap / n2
        x, y = px + gap / n2 * a[j, 0], py + gap / n2 * a[j, 1]
        dist = np.hypot(x - px, y - py)
        if lam >= -_KKT_TOL and dist < best and _holds(a, e, x, y):
            found, best, bx, by = True, dist, x, y
            blam = lam if j < n_rows else 0.0
    for j in range(c):
        for m in range(j + 1, c):
            det = a[j, 0] * a[m, 1] - a[j, 1] * a[m, 0]
            scale = np.sqrt((a[j, 0] ** 2 + a[j, 1] ** 2) * (a[m, 0] ** 2 + a[m, 1] ** 2))
            if not abs(det) > 1e-12 * scale:
                continue
            x = (e[j] * a[m, 1] - e[m] * a[j, 1]) / det
            y = (a[j, 0] * e[m] - a[m, 0] * e[j]) / det
            dx, dy = 2.0 * (x - px), 2.0 * (y - py)
            lam_j = (dx * a[m, 1] - a[m, 0] * dy) / det
            lam_m = (a[j, 0] * dy - dx * a[j, 1]) / det
            dist = np.hypot(x - px, y - py)
            if lam_j >= -_KKT_TOL and lam_m >= -_KKT_TOL and dist < best and _holds(a, e, x, y):
                found, best, bx, by = True, dist, x, y
                blam = max(lam_j if j < n_rows else 0.0, lam_m if m < n_rows else 0.0)
    return found, bx, by, blam


def solve_vessel_qp(
    normal: np.ndarray,
    bound: np.ndarray,
    u_perf: np.ndarray,
    u_max: float,
    *,
    normals: np.ndarray,
    apothem: float,
    slack_weight: float,
    eps: float = 1e-6,
    max_iter: int = 20000,
) -> VesselSolution:
    """One vessel's QP: min |u - u_perf|^2 + w sum s_k, g_k . u + s_k >= beta_k, s >= 0, polygon.

    The polygon is n_m . u <= U_max cos(pi / M) (``normals`` (M, 2), ``apothem``
    cos(pi / M)). First without slack (:func:`_hard_optimum`): if that problem is feasible and
    every barrier row's multiplier lambda_k <= w there, its optimum with s = 0 satisfies the
    KKT conditions of the slack problem (lambda_k in [0, w] is a subgradient of
    w max(0, beta_k - g_k . u)), so it is the slack problem's unique optimum (status
    ``"exact"``). Otherwise OSQP solves the slack problem, set up afresh: variables
    z = (u_x, u_y, s_1 .. s_R), cost |u|^2 - 2 u_perf . u + w sum s (the objective less the
    constant |u_perf|^2), polished, tolerances ``eps``, at most ``max_iter`` iterations.

    Parameters
    ----------
    normal : array (R, 2)
        The rows' g_k.
    bound : array (R,)
        Their beta_k [m/s].
    u_perf : array (2,)
        The vessel's performance control [m/s].
    u_max : float
        Its U_max [m/s].
    normals, apothem : array (M, 2), float
        The input polygon (:func:`~safeswarm.filters.barriers.input_polygon`).
    slack_weight : float
        w [per m/s].
    eps, max_iter : float, int
        OSQP's tolerances and iteration limit.

    Returns
    -------
    VesselSolution
    """
    r, m = bound.size, normals.shape[0]
    if not (np.all(np.isfinite(normal)) and np.all(np.isfinite(bound))):
        return VesselSolution("invalid QP data (non-finite)", None, np.zeros(r), 0)
    hard = _hard_optimum(normal, bound, u_perf, u_max * apothem, normals)
    if hard is not None and hard[1] <= slack_weight:
        return VesselSolution("exact", hard[0], np.zeros(r), 0)
    # the constraint matrix in CSC, column by column: u_x and u_y on the r rows and the m
    # sides, then each slack on its row and on its own s_k >= 0 row (2 r + m rows)
    k = np.arange(r)
    a = sp.csc_matrix(
        (
            np.concatenate([normal[:, 0], normals[:, 0], normal[:, 1], normals[:, 1],
                            np.ones(2 * r)]),
            np.concatenate([np.arange(r + m), np.arange(r + m),
                            np.column_stack([k, r + m + k]).ravel()]),
            np.concatenate([[0, r + m], 2 * (r + m) + 2 * np.arange(r + 1)]),
        ),
        shape=(2 * r + m, 2 + r),
    )  # fmt: skip
    hessian = sp.csc_matrix(
        (np.array([2.0, 2.0]), np.array([0, 1]), np.concatenate([[0, 1], np.full(r + 1, 2)])),
        shape=(2 + r, 2 + r),
    )
    solver = osqp.OSQP()
    solver.setup(
        P=hessian,
        q=np.concatenate([-2.0 * u_perf, np.full(r, slack_weight)]),
        A=a,
        l=np.concatenate([bound, np.full(m, -np.inf), np.zeros(r)]),
        u=np.concatenate([np.full(r, np.inf), np.full(m, u_max * apothem), np.full(r, np.inf)]),
        verbose=False,
        polishing=True,
        eps_abs=eps,
        eps_rel=eps,
        max_iter=max_iter,
    )
    res = solver.solve(raise_error=False)
    if res.info.status_val != osqp.SolverStatus.OSQP_SOLVED or res.x is None:
        return VesselSolution(str(res.info.status), None, np.zeros(r), int(res.info.iter))
    return VesselSolution(str(res.info.status), res.x[:2].copy(), res.x[2:], int(res.info.iter))
