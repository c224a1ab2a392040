"""The CBF-QP's barrier rows and the sparse QP that carries them.

For a pair (i, j) with relative position q_ij and the one-step prediction under the forecast
p_ij = q_ij + dt (v^_i - v^_j), :func:`pair_bounds` gives the unit vector p / |p| and the
normalised lower bounds of the two rows of :class:`~safeswarm.filters.cbf.CBFQP`,

    collision      b_coll = (r_c^2 + (1 - gamma) (|q|^2 - r_c^2) - |p|^2) / (2 sqrt(2) dt |p|),
    connectivity   b_conn = ((1 - gamma) (R_c^2 - |q|^2) - R_c^2 + |p|^2
                             + dt^2 (U_i + U_j)^2) / (2 sqrt(2) dt |p|),

asked as a . u + s >= b with a = (+-1/sqrt 2) (p/|p| on u_i, -p/|p| on u_j) (|a| = 1): +
for collision rows, - for connectivity rows. A row that no admissible control can violate,
b <= -(U_i + U_j) / sqrt 2 (the largest |a . u| over the input discs), is switched off
(lower bound -inf).

The QP (:func:`qp_layout`) is over z = (u_a for the carried vessels a, x and y, then one
slack per barrier row), with the rows

    2 P collision and connectivity rows (P pairs; each touches u_i, u_j and its slack),
    one lambda_2 row (``edges="lambda2"``: all controls and its slack),
    M polygon rows n_m . u_a <= U_a cos(pi / M) per carried vessel,
    s_k >= 0,

and cost sum_a |u_a|^2 - 2 u_perf,a . u_a + w sum_k s_k. Its sparsity is fixed for a pair
list, so OSQP is set up once per pair list and then only updated and warm-started: the
matrix entries live in ``coo_vals`` (row by row in the order above, the pair rows in blocks
of P per column kind: u_i,x, u_i,y, u_j,x, u_j,y, slack), and ``perm`` maps them to the CSC
data order (found by building the matrix once with the entries tagged 1..nnz). Without
pruning the pair list is all N (N - 1) / 2 pairs and every vessel is carried; with pruning
only the pairs whose rows can be on are listed and only their vessels carried (every other
vessel's problem separates: its optimum is the projection Pi_a(u_perf,a)).

Each step's data thus live in two places: the QP's own arrays (matrix entries, bounds,
linear cost), built once per pair list and updated in place, and a :class:`BarrierStep`
record returned by the data fill and handed to the shortcut test and the solve.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from safeswarm.filters.barriers import connectivity_pairs, smooth_fiedler

__all__ = [
    "SLACK_TOL",
    "BarrierStep",
    "QPLayout",
    "fill_lambda2_row",
    "fill_pair_rows",
    "pair_bounds",
    "qp_layout",
    "relaxed_vessels",
    "row_values",
    "separable_warm_start",
]

SLACK_TOL = 1e-5  # [m/s]: a normalised row violated by more than this counts as relaxed


@dataclass(frozen=True, eq=False)
class BarrierStep:
    """One step's barrier data beside the QP arrays.

    Returned by :meth:`~safeswarm.filters.cbf.CBFQP.barrier_step`.

    Attributes
    ----------
    positions : array (N, 2)
        The observed positions q [m].
    conn_open : array (P,)
        Every pair's connectivity lower bound b_k, as if the pair were a protected link
        (-inf where the row cannot bind), capped like every bound.
    maybe_linked : array (P,) of bool
        The pairs that some link choice may protect
        (:func:`~safeswarm.filters.barriers.may_be_linked`; none for ``edges="lambda2"``).
    lambda2_lost : bool
        ``edges="lambda2"`` only: the smooth graph is disconnected (lambda_2 <= 1e-9 or no
        usable gradient), so its barrier cannot be enforced this step.
    r_com : float
        R_com [m].
    edges : str
        The filter's link choice.
    known_links : array (P,) of bool or None
        The protected links when the pruned filter computed them already over its pairs.
    delivered : array (N, N) of bool or None
        The delivered links (:attr:`~safeswarm.filters.base.Observation.links`; None: every
        pair): the protected links are chosen among them.
    """

    positions: np.ndarray
    conn_open: np.ndarray
    maybe_linked: np.ndarray
    lambda2_lost: bool
    r_com: float
    edges: str
    known_links: np.ndarray | None = None
    delivered: np.ndarray | None = None

    @cached_property
    def links(self) -> np.ndarray:
        """Mask (P,) of the protected links, :func:`~safeswarm.filters.barriers.connectivity_pairs`.

        Computed once; ``known_links`` when the pruned filter computed them already over its
        pairs.
        """
        if self.known_links is not None:
            return self.known_links
        return connectivity_pairs(self.positions, self.r_com, self.edges, self.delivered)


def pair_bounds(
    q: np.ndarray,
    v_hat: np.ndarray,
    u_max: np.ndarray,
    iu: np.ndarray,
    ju: np.ndarray,
    dt: float,
    gamma: float,
    r_coll: float,
    r_conn: float,
) -> dict[str, np.ndarray]:
    """Per pair (iu, ju): the one-step prediction, its unit vector and the rows' bounds.

    The prediction p_ij = q_ij + dt (v^_i - v^_j), its unit vector, |q_ij|^2, the
    normalised lower bounds of the collision and connectivity rows and where each row is on
    (b > -(U_i + U_j) / sqrt 2 and |p| > 0).

    Parameters
    ----------
    q, v_hat : arrays (N, 2)
        Positions [m] and the forecast currents there [m/s].
    u_max : array (N,)
        U_max,i [m/s].
    iu, ju : int arrays (P,)
        The pairs.
    dt, gamma : float
        Prediction step [s] and barrier decay rate.
    r_coll, r_conn : float
        r_c = R_coll + collision margin and R_c = R_com - connectivity margin [m].

    Returns
    -------
    dict
        ``unit`` (P, 2), ``q2``, ``b_coll``, ``b_conn`` (P,) and the masks ``active_coll``,
        ``active_conn`` (P,).
    """
    gam = gamma
    qij = q[iu] - q[ju]
    p = qij + dt * (v_hat[iu] - v_hat[ju])
    p2 = np.einsum("kc,kc->k", p, p)
    q2 = np.einsum("kc,kc->k", qij, qij)
    pn = np.sqrt(p2)
    unit = np.divide(p, pn[:, None], out=np.zeros_like(p), where=pn[:, None] > 0)
    reach = (u_max[iu] + u_max[ju]) / np.sqrt(2.0)  # max |a . u| over admissible u
    norm = 2.0 * dt * pn * np.sqrt(2.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        b_coll = (r_coll**2 + (1 - gam) * (q2 - r_coll**2) - p2) / norm
        hc = r_conn**2 - q2
        b_conn = (1 - gam) * hc - r_conn**2 + p2 + (dt * (u_max[iu] + u_max[ju])) ** 2
        b_conn = b_conn / norm
    return {
        "unit": unit,
        "q2": q2,
        "b_coll": b_coll,
        "b_conn": b_conn,
        "active_coll": (pn > 0) & (b_coll > -reach),
        "active_conn": (pn > 0) & (b_conn > -reach),
    }


class QPLayout(NamedTuple):
    """The QP's fixed structure for one pair list (:func:`qp_layout`).

    Attributes
    ----------
    vessels : int array (V,)
        The vessels whose controls the QP carries (sorted).
    a_template : scipy.sparse.csc_matrix
        The constraint matrix's pattern (its data: the tags 1..nnz).
    perm : int array (nnz,)
        CSC data order of the entries ``coo_vals``: ``data = coo_vals[perm]``.
    coo_vals : array (nnz,)
        The matrix entries in row order, the fixed ones (polygon normals, slack ones) set,
        the barrier rows' to be filled each step.
    n_pairs, n_rows_bar : int
        Pairs P and barrier rows (2 P, + 1 for lambda_2).
    lower, upper : arrays (rows,)
        Row bounds: barrier rows -inf (to be filled), polygon rows +inf above (to be
        filled), s >= 0.
    q : array (2 V + n_rows_bar,)
        Linear cost: 0 on the controls (to be filled), the slack weight on the slacks.
    p : scipy.sparse.csc_matrix
        The quadratic cost diag(2 on the controls, 0 on the slacks).
    """

    vessels: np.ndarray
    a_template: sp.csc_matrix
    perm: np.ndarray
    coo_vals: np.ndarray
    n_pairs: int
    n_rows_bar: int
    lower: np.ndarray
    upper: np.ndarray
    q: np.ndarray
    p: sp.csc_matrix


def qp_layout(
    pairs: tuple[np.ndarray, np.ndarray],
    n_fleet: int,
    normals: np.ndarray,
    lambda2: bool,
    prune: bool,
    slack_weight: float,
) -> QPLayout:
    """The QP's structure for the pair list ``pairs`` of a fleet of ``n_fleet`` vessels.

    The vessels carried are all, or (``prune`` without ``lambda2``) those of the pairs: any
    other vessel's problem separates, its optimum is Pi_i(u_perf,i). ``normals`` (M, 2) are
    the input polygon's; ``lambda2`` adds the one lambda_2 row.
    """
    iu, ju = pairs
    n_pairs, m = iu.size, normals.shape[0]
    n_rows_bar = 2 * n_pairs + (1 if lambda2 else 0)
    if prune and not lambda2:
        vessels = np.unique(np.concatenate([iu, ju])).astype(np.int64)
    else:
        vessels = np.arange(n_fleet)
    nv = vessels.size
    iu, ju = np.searchsorted(vessels, iu), np.searchsorted(vessels, ju)
    n_u = 2 * nv
    n = nv
    n_var = n_u + n_rows_bar
    r_parts, c_parts = [], []
    # barrier rows: pair rows touch u_i, u_j (x, y) and their own slack
    for block in range(2):
        r = block * n_pairs + np.arange(n_pairs)
        for c in (2 * iu, 2 * iu + 1, 2 * ju, 2 * ju + 1, n_u + r):
            r_parts.append(r)
            c_parts.append(c)
    if lambda2:
        r0 = 2 * n_pairs
        r_parts += [np.full(n_u, r0), np.array([r0])]
        c_parts += [np.arange(n_u), np.array([n_u + r0])]
    # input polygon rows, then slack >= 0 rows
    vessel = np.repeat(np.arange(n), m)
    poly_r = n_rows_bar + np.arange(n * m)
    r_parts += [poly_r, poly_r]
    c_parts += [2 * vessel, 2 * vessel + 1]
    slack_r = n_rows_bar + n * m + np.arange(n_rows_bar)
    r_parts.append(slack_r)
    c_parts.append(n_u + np.arange(n_rows_bar))
    r_idx, c_idx = np.concatenate(r_parts), np.concatenate(c_parts)
    n_rows = n_rows_bar + n * m + n_rows_bar
    # a CSC matrix whose data order we know: tag entries 1..nnz, read the permutation
    tagged = sp.csc_matrix((np.arange(1.0, r_idx.size + 1), (r_idx, c_idx)), shape=(n_rows, n_var))
    perm = tagged.data.astype(np.int64) - 1
    coo_vals = np.zeros(r_idx.size)
    coo_vals[n_pairs * 5 * 2 + (n_u + 1 if lambda2 else 0) :] = np.concatenate(
        [np.tile(normals[:, 0], n), np.tile(normals[:, 1], n), np.ones(n_rows_bar)]
    )
    lower = np.full(n_rows, -np.inf)
    upper = np.full(n_rows, np.inf)
    lower[n_rows_bar + n * m :] = 0.0
    q_vec = np.concatenate([np.zeros(n_u), np.full(n_rows_bar, slack_weight)])
    p_mat = sp.diags(np.concatenate([np.full(n_u, 2.0), np.zeros(n_rows_bar)])).tocsc()
    return QPLayout(vessels, tagged, perm, coo_vals, n_pairs, n_rows_bar, lower, upper, q_vec,
                    p_mat)  # fmt: skip


def fill_pair_rows(vals: np.ndarray, unit: np.ndarray, k: int) -> None:
    """Write the k pairs' collision and connectivity row entries into ``vals`` (in place).

    +unit / sqrt 2 on u_i and -unit / sqrt 2 on u_j for collisions, the opposite for
    connectivity, 1 on each row's slack.
    """
    s2 = 1.0 / np.sqrt(2.0)
    for block, sign in ((0, 1.0), (1, -1.0)):
        base = block * 5 * k
        vals[base : base + k] = sign * s2 * unit[:, 0]
        vals[base + k : base + 2 * k] = sign * s2 * unit[:, 1]
        vals[base + 2 * k : base + 3 * k] = -sign * s2 * unit[:, 0]
        vals[base + 3 * k : base + 4 * k] = -sign * s2 * unit[:, 1]
        vals[base + 4 * k : base + 5 * k] = 1.0


def fill_lambda2_row(
    vals: np.ndarray,
    lower: np.ndarray,
    q: np.ndarray,
    v_hat: np.ndarray,
    k: int,
    r_com: float,
    gamma: float,
    lambda_min: float,
    dt: float,
) -> bool:
    """Write the lambda_2 row (after the 2 k pair rows) into ``vals`` and ``lower``, in place.

    Returns whether the row is lost.

    The barrier lambda_2 + dt g . (v^ + u) >= lambda_min + (1 - gamma) (lambda_2 - lambda_min)
    (g the gradient of the smooth lambda_2,
    :func:`~safeswarm.filters.barriers.smooth_fiedler`) normalised by |g|:
    (g / |g|) . u >= (-gamma (lambda_2 - lambda_min) / dt - g . v^) / |g|. A disconnected
    smooth graph (lambda_2 <= 1e-9, or |g| <= 1e-12: a repeated eigenvalue) has no usable
    gradient: the barrier is already violated and cannot be enforced this step, the row is
    zero and switched off, and True is returned.
    """
    n = q.shape[0]
    lam, grad = smooth_fiedler(q, r_com)
    gn = np.sqrt(np.sum(grad * grad))  # not BLAS's nrm2 (its kernels differ by CPU)
    lost = bool(lam <= 1e-9 or gn <= 1e-12)
    if lost:
        vals[10 * k : 10 * k + 2 * n] = 0.0
        lower[2 * k] = -np.inf
    else:
        vals[10 * k : 10 * k + 2 * n] = grad.ravel() / gn
        rhs = -gamma * (lam - lambda_min) / dt - np.sum(grad * v_hat)
        lower[2 * k] = rhs / gn
    vals[10 * k + 2 * n] = 1.0
    return lost


def row_values(
    vals: np.ndarray,
    pairs: tuple[np.ndarray, np.ndarray],
    n_rows_bar: int,
    lambda2: bool,
    u: np.ndarray,
) -> np.ndarray:
    """a_k . u for every barrier row k (n_rows_bar,), for the fleet's controls ``u`` (N, 2).

    Read from the matrix entries ``vals`` (:attr:`QPLayout.coo_vals`).
    """
    iu, ju = pairs
    k, n = iu.size, u.shape[0]
    out = np.empty(n_rows_bar)
    for block in range(2):
        c = vals[block * 5 * k : (block * 5 + 4) * k].reshape(4, k)
        out[block * k : (block + 1) * k] = (
            c[0] * u[iu, 0] + c[1] * u[iu, 1] + c[2] * u[ju, 0] + c[3] * u[ju, 1]
        )
    if lambda2:
        out[2 * k] = np.sum(vals[10 * k : 10 * k + 2 * n] * u.ravel())
    return out


def relaxed_vessels(
    slack: np.ndarray, pairs: tuple[np.ndarray, np.ndarray], n: int, lambda2_relaxed: bool
) -> np.ndarray:
    """Mask (n,) of the vessels of a pair whose collision or connectivity slack is relaxed.

    Relaxed: the slack exceeds ``SLACK_TOL``; every vessel when ``lambda2_relaxed`` (the
    lambda_2 row needed slack or could not be enforced).
    """
    relaxed = np.zeros(n, dtype=bool)
    iu, ju = pairs
    k = iu.size
    for block in range(2):
        hot = slack[block * k : (block + 1) * k] > SLACK_TOL
        relaxed[iu[hot]] = True
        relaxed[ju[hot]] = True
    if lambda2_relaxed:
        relaxed[:] = True
    return relaxed


def separable_warm_start(
    u_hat: np.ndarray,
    mult: np.ndarray,
    vessels: np.ndarray,
    n_rows_bar: int,
    n_rows: int,
    slack_weight: float,
) -> tuple[np.ndarray, np.ndarray]:
    """OSQP's primal-dual optimum (x, y) when no barrier row binds.

    x: the controls u^ (N, 2) of the carried ``vessels`` and zero slacks; y: the optimal
    duals of the ``n_rows`` rows.

    With OSQP's convention (P x + q + A^T y = 0, y < 0 on active lower bounds) these are
    y = 0 on the barrier rows (none binds), 2 mu on the polygon rows (mu (N, M) the
    projection's multipliers: 2 (u^ - u_perf) + sum_m y_m n_m = 0) and -w on the rows
    s >= 0 (w + y_k = 0 for each slack).
    """
    nb = n_rows_bar
    y = np.zeros(n_rows)
    mult = mult[vessels]
    y[nb : nb + mult.size] = 2.0 * mult.ravel()
    y[nb + mult.size :] = -slack_weight
    return np.concatenate([u_hat[vessels].ravel(), np.zeros(nb)]), y
