"""The fleet's communication graph: threshold graph, edge hysteresis, Laplacian, Fiedler value.

Vessels i and j are linked in the threshold graph G(q, R_com) iff |q_i - q_j| < R_com
(paper, Sec. II-B). With adjacency A and degree matrix D = diag(sum_j a_ij) the Laplacian
L = D - A is positive semi-definite; its second smallest eigenvalue lambda_2 (the algebraic
connectivity, or Fiedler value) is positive iff the graph is connected.

Every function works on one configuration, positions (N, 2) or a graph (N, N), and broadcasts
over leading axes, e.g. a trajectory's positions (T, N, 2) -> graphs (T, N, N) -> (T,) values.
All pairs are processed at once (no per-vessel Python loops).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "CONNECTIVITY_TOL_PER_VERTEX",
    "adjacency",
    "algebraic_connectivity",
    "connectivity_tol",
    "degree",
    "fiedler_value",
    "initial_edges",
    "is_connected",
    "isolated_count",
    "laplacian",
    "pairwise_distances",
    "update_edges",
]

#: lambda_2 > CONNECTIVITY_TOL_PER_VERTEX * N counts as connected (see :func:`connectivity_tol`).
CONNECTIVITY_TOL_PER_VERTEX = 1e-9


def _positions(xy: np.ndarray) -> np.ndarray:
    xy = np.asarray(xy, dtype=float)
    if xy.ndim < 2 or xy.shape[-1] != 2:
        raise ValueError(f"xy: expected positions of shape (..., N, 2), got {xy.shape}")
    return xy


def _square(adj: np.ndarray, name: str = "adj") -> np.ndarray:
    adj = np.asarray(adj)
    if adj.ndim < 2 or adj.shape[-1] != adj.shape[-2]:
        raise ValueError(f"{name}: expected a square matrix of shape (..., N, N), got {adj.shape}")
    return adj


def pairwise_distances(xy: np.ndarray) -> np.ndarray:
    """Euclidean distances d_ij = |q_i - q_j| [m] of positions (..., N, 2) -> (..., N, N).

    The result is exactly symmetric with an exactly zero diagonal.
    """
    xy = _positions(xy)
    diff = xy[..., :, None, :] - xy[..., None, :, :]
    return np.hypot(diff[..., 0], diff[..., 1])


def adjacency(xy: np.ndarray, r_com: float) -> np.ndarray:
    """Threshold graph a_ij = [|q_i - q_j| < R_com and i != j]: (..., N, 2) -> bool (..., N, N)."""
    d = pairwise_distances(xy)
    n = d.shape[-1]
    return (d < r_com) & ~np.eye(n, dtype=bool)


def initial_edges(xy: np.ndarray, r_com: float) -> np.ndarray:
    """Hysteresis edges at the first instant: sigma_ij = a_ij (an edge exists iff d < R_com)."""
    return adjacency(xy, r_com)


def update_edges(edges: np.ndarray, xy: np.ndarray, r_com: float, epsilon: float) -> np.ndarray:
    """One step of the edge hysteresis sigma_ij (paper Eq. 8).

    .. math::

        \\sigma_{ij}[t] = \\begin{cases}
            [\\, d_{ij} < R_{com} \\,] & \\text{if } \\sigma_{ij}[t^-] = 1
                \\quad\\text{(kept while } d < R, \\text{ dropped at } d \\ge R) \\\\
            [\\, d_{ij} < R_{com} - \\varepsilon \\,] & \\text{if } \\sigma_{ij}[t^-] = 0
                \\quad\\text{(added only once } d < R - \\varepsilon)
        \\end{cases}

    Parameters
    ----------
    edges : bool array (..., N, N)
        Previous indicator sigma[t^-]; must be symmetric (the result then is too).
    xy : array (..., N, 2)
        Positions at t [m].
    r_com, epsilon : float
        Communication range R_com and hysteresis width eps [m].

    Returns
    -------
    bool array (..., N, N)
        sigma[t], diagonal False.
    """
    edges = _square(edges, "edges").astype(bool)
    if not np.array_equal(edges, np.swapaxes(edges, -1, -2)):
        raise ValueError("edges: must be symmetric")
    d = pairwise_distances(xy)
    if d.shape[-2:] != edges.shape[-2:]:
        raise ValueError(f"edges: shape {edges.shape} does not match {d.shape[-1]} positions")
    new = np.where(edges, d < r_com, d < r_com - epsilon)
    return new & ~np.eye(d.shape[-1], dtype=bool)


def degree(adj: np.ndarray) -> np.ndarray:
    """Vertex degrees deg(i) = sum_{j != i} a_ij of (..., N, N) -> (..., N) (diagonal ignored)."""
    adj = _square(adj)
    a = np.asarray(adj, dtype=float)
    return a.sum(axis=-1) - np.diagonal(a, axis1=-2, axis2=-1)


def laplacian(adj: np.ndarray) -> np.ndarray:
    """Graph Laplacian L = D - A (float) of adjacency (..., N, N); self-loops are ignored.

    ``adj`` may be boolean or carry non-negative edge weights; it should be symmetric.
    """
    adj = _square(adj)
    n = adj.shape[-1]
    off = np.where(np.eye(n, dtype=bool), 0.0, np.asarray(adj, dtype=float))
    lap = -off
    idx = np.arange(n)
    lap[..., idx, idx] = off.sum(axis=-1)
    return lap


def algebraic_connectivity(adj: np.ndarray) -> float | np.ndarray:
    """Fiedler value lambda_2(L(G)) of a symmetric adjacency (..., N, N).

    lambda_2 is the second smallest eigenvalue of L = D - A (``numpy.linalg.eigvalsh``),
    clipped below at 0 (L is positive semi-definite; rounding can give -1e-16). Convention
    for N < 2: lambda_2 = 0.0 -- a lone vessel has no link, consistent with it counting as
    isolated in :func:`isolated_count` and as not connected in :func:`is_connected`.

    Returns
    -------
    float for one graph, array (...,) for a stack.
    """
    adj = _square(adj)
    if not np.array_equal(adj, np.swapaxes(adj, -1, -2)):
        raise ValueError("adj: must be symmetric (undirected graph)")
    n = adj.shape[-1]
    if n < 2:
        lam2 = np.zeros(adj.shape[:-2])
    else:
        lam2 = np.maximum(np.linalg.eigvalsh(laplacian(adj))[..., 1], 0.0)
    return float(lam2) if lam2.ndim == 0 else lam2


def fiedler_value(xy: np.ndarray, r_com: float) -> float | np.ndarray:
    """lambda_2 of the threshold graph G(q, R_com) (paper Eq. 6 before the min over time).

    Positions (N, 2) give a float, (T, N, 2) an array (T,). See :func:`algebraic_connectivity`.
    """
    return algebraic_connectivity(adjacency(xy, r_com))


def connectivity_tol(n: int) -> float:
    """Tolerance tau(N) = 1e-9 N on lambda_2: a graph counts as connected iff lambda_2 > tau.

    Rounding in ``eigvalsh`` is about N * 1e-16 * |L| <= 2 N^2 * 1e-16, far below tau, while a
    connected graph has lambda_2 >= 4 / (N diam) >= 4 / N^2 (Mohar, 1991), far above tau for
    every fleet with N < 1500.
    """
    return CONNECTIVITY_TOL_PER_VERTEX * max(int(n), 1)


def is_connected(xy: np.ndarray, r_com: float, tol: float | None = None) -> bool | np.ndarray:
    """Whether the threshold graph is connected: lambda_2 > tol (default :func:`connectivity_tol`).

    A fleet of one vessel has lambda_2 = 0 by convention and is reported as not connected.
    Positions (N, 2) give a bool, (T, N, 2) a bool array (T,).
    """
    xy = _positions(xy)
    tol = connectivity_tol(xy.shape[-2]) if tol is None else tol
    res = np.asarray(fiedler_value(xy, r_com)) > tol
    return bool(res) if res.ndim == 0 else res


def isolated_count(adj: np.ndarray) -> int | np.ndarray:
    """Number of degree-0 vertices, M(deg(i) = 0) of paper Eq. (7): (..., N, N) -> int or (...,)."""
    res = np.count_nonzero(degree(adj) == 0, axis=-1)
    return int(res) if np.ndim(res) == 0 else res
