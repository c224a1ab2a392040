"""The fleet's communication graph: threshold graph, edge hysteresis, Laplacian, Fiedler value.

Vessels i and j are linked in the threshold graph G(q, R_com) iff |q_i - q_j| < R_com
(paper, Sec. II-B). With adjacency A and degree matrix D = diag(sum_j a_ij) the Laplacian
L = D - A is positive semi-definite; its second smallest eigenvalue lambda_2 (the algebraic
connectivity, or Fiedler value) is positive iff the graph is connected.

Every function works on one configuration, positions (N, 2) or a graph (N, N), and broadcasts
over leading axes, e.g. a trajectory's positions (T, N, 2) -> graphs (T, N, N) -> (T,) values.
All pairs are processed at once (no per-vessel Python loops).

Large fleets: :func:`threshold_pairs`, :func:`min_pair_distance`, :func:`sparse_laplacian` and
:func:`sparse_algebraic_connectivity` give the same graph quantities for one configuration from
neighbour queries (a k-d tree) and sparse matrices: memory O(N + edges) instead of O(N^2).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import eigsh
from scipy.spatial import cKDTree

from safeswarm._spectra import kth_eigenvalue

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
    "min_pair_distance",
    "pairwise_distances",
    "sparse_algebraic_connectivity",
    "sparse_laplacian",
    "threshold_pairs",
    "update_edges",
]

#: lambda_2 > CONNECTIVITY_TOL_PER_VERTEX * N counts as connected (see :func:`connectivity_tol`).
CONNECTIVITY_TOL_PER_VERTEX = 1e-9

#: :func:`sparse_algebraic_connectivity` uses the dense eigensolver up to this many vertices.
DENSE_EIGEN_MAX_VERTICES = 128

#: Candidate pairs of the k-d tree are taken within R (1 + _QUERY_MARGIN) and then tested
#: with the same distance as :func:`pairwise_distances`; the tree's own distance differs
#: from ``numpy.hypot`` by a few ulps, far below the margin.
_QUERY_MARGIN = 1e-9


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
    n = xy.shape[-2]
    flat = np.ascontiguousarray(xy.reshape(-1, n, 2), dtype=float)
    return _pair_hypot(flat).reshape(*xy.shape[:-1], n)


@njit(cache=True)
def _pair_hypot(q):  # pragma: no cover - compiled
    """d[t, i, j] = hypot(x_i - x_j, y_i - y_j) of positions q (T, N, 2), one triangle mirrored.

    ``np.hypot`` of the pair differences value for value (libm's hypot, symmetric in the
    signs of its arguments), half of the pairs evaluated.
    """
    nt, n = q.shape[0], q.shape[1]
    out = np.empty((nt, n, n))
    for t in range(nt):
        for i in range(n):
            out[t, i, i] = np.hypot(q[t, i, 0] - q[t, i, 0], q[t, i, 1] - q[t, i, 1])
            for j in range(i + 1, n):
                d = np.hypot(q[t, i, 0] - q[t, j, 0], q[t, i, 1] - q[t, j, 1])
                out[t, i, j] = d
                out[t, j, i] = d
    return out


def adjacency(xy: np.ndarray, r_com: float) -> np.ndarray:
    """Threshold graph a_ij = [|q_i - q_j| < R_com and i != j]: (..., N, 2) -> bool (..., N, N)."""
    d = pairwise_distances(xy)
    n = d.shape[-1]
    return (d < r_com) & ~np.eye(n, dtype=bool)


def initial_edges(xy: np.ndarray, r_com: float) -> np.ndarray:
    """Hysteresis edges at the first instant: sigma_ij = a_ij (an edge exists iff d < R_com)."""
    return adjacency(xy, r_com)


def update_edges(edges: np.ndarray, xy: np.ndarray, r_com: float, epsilon: float) -> np.ndarray:
    r"""One step of the edge hysteresis sigma_ij (paper Eq. 8).

    .. math::

        \sigma_{ij}[t] = \begin{cases}
            [\, d_{ij} < R_{com} \,] & \text{if } \sigma_{ij}[t^-] = 1
                \quad\text{(kept while } d < R, \text{ dropped at } d \ge R) \\
            [\, d_{ij} < R_{com} - \varepsilon \,] & \text{if } \sigma_{ij}[t^-] = 0
                \quad\text{(added only once } d < R - \varepsilon)
        \end{cases}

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

    lambda_2 is the second smallest eigenvalue of L = D - A
    (:func:`~safeswarm._spectra.kth_eigenvalue`: the same bits on every CPU, unlike LAPACK's),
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
        lam2 = np.maximum(kth_eigenvalue(laplacian(adj), 1), 0.0)
    return float(lam2) if lam2.ndim == 0 else lam2


def fiedler_value(xy: np.ndarray, r_com: float) -> float | np.ndarray:
    """lambda_2 of the threshold graph G(q, R_com) (paper Eq. 6 before the min over time).

    Positions (N, 2) give a float, (T, N, 2) an array (T,). See :func:`algebraic_connectivity`.
    """
    return algebraic_connectivity(adjacency(xy, r_com))


def connectivity_tol(n: int) -> float:
    """Tolerance tau(N) = 1e-9 N on lambda_2: a graph counts as connected iff lambda_2 > tau.

    Rounding in the eigensolver is about N * 1e-16 * |L| <= 2 N^2 * 1e-16, far below tau, while a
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


# --- one configuration from neighbour queries (large fleets) ----------------------------------


def _pair_distances(xy: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """d_ij for index arrays, computed exactly as :func:`pairwise_distances` does."""
    diff = xy[i] - xy[j]
    return np.hypot(diff[:, 0], diff[:, 1])


def threshold_pairs(
    xy: np.ndarray, r_com: float, tree: cKDTree | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Edges {i < j : |q_i - q_j| < R_com} of the threshold graph of positions (N, 2).

    The k-d tree lists the candidate pairs within R_com (1 + 1e-9); each candidate's
    distance is then computed as in :func:`pairwise_distances` and the strict test d < R_com
    applied, so the edge set equals that of :func:`adjacency` exactly. Memory O(N + edges).

    Returns
    -------
    i, j : int arrays (E,)
        Edge end points, i < j, in lexicographic order.
    d : float array (E,)
        Their distances [m].
    """
    xy = _positions(xy)
    if xy.ndim != 2:
        raise ValueError(f"xy: expected positions of shape (N, 2), got {xy.shape}")
    tree = cKDTree(xy) if tree is None else tree
    cand = tree.query_pairs(r_com * (1.0 + _QUERY_MARGIN), output_type="ndarray")
    if cand.size == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty, np.zeros(0)
    i, j = np.minimum(cand[:, 0], cand[:, 1]), np.maximum(cand[:, 0], cand[:, 1])
    d = _pair_distances(xy, i, j)
    keep = d < r_com
    i, j, d = i[keep], j[keep], d[keep]
    order = np.lexsort((j, i))
    return i[order], j[order], d[order]


def min_pair_distance(xy: np.ndarray, tree: cKDTree | None = None) -> float:
    """d_min = min_{i<j} |q_i - q_j| [m] of positions (N, 2); +inf for N < 2.

    Each vessel's nearest neighbour comes from the k-d tree (``query(k=2)``); the tree's
    minimum is then refined over all pairs within (1 + 1e-9) of it with the distance of
    :func:`pairwise_distances`, so the value equals the all-pairs minimum exactly.
    """
    xy = _positions(xy)
    n = xy.shape[0]
    if n < 2:
        return float("inf")
    tree = cKDTree(xy) if tree is None else tree
    _, idx = tree.query(xy, k=2)
    own = np.arange(n)
    # the first hit is the vessel itself unless another one sits on it (distance 0 then)
    other = np.where(idx[:, 0] == own, idx[:, 1], idx[:, 0])
    d_tree = float(_pair_distances(xy, own, other).min())
    if d_tree == 0.0:
        return 0.0
    near = tree.query_pairs(d_tree * (1.0 + _QUERY_MARGIN), output_type="ndarray")
    if near.size == 0:  # cannot happen (the tree's pair is within the margin); be safe
        return d_tree
    return float(min(d_tree, _pair_distances(xy, near[:, 0], near[:, 1]).min()))


def sparse_laplacian(n: int, i: np.ndarray, j: np.ndarray) -> sp.csr_matrix:
    """Laplacian L = D - A (CSR, float) of the graph on n vertices with edges (i, j), i != j.

    Each undirected edge is listed once; the result equals :func:`laplacian` of the dense
    adjacency.
    """
    i, j = np.asarray(i, dtype=np.intp), np.asarray(j, dtype=np.intp)
    ones = np.ones(2 * i.size)
    adj = sp.csr_matrix((ones, (np.concatenate([i, j]), np.concatenate([j, i]))), shape=(n, n))
    return (sp.diags(np.asarray(adj.sum(axis=1)).ravel()) - adj).tocsr()


def sparse_algebraic_connectivity(lap: sp.spmatrix, *, dense_max: int | None = None) -> float:
    """Fiedler value lambda_2 of a sparse graph Laplacian (N, N), as :func:`algebraic_connectivity`.

    1. N < 2: 0.0 (convention of :func:`algebraic_connectivity`).
    2. More than one connected component (``scipy.sparse.csgraph.connected_components``):
       lambda_2 = 0 exactly. (The dense eigensolver returns rounding noise of size
       ~N 1e-16 there, below tau(N) = 1e-9 N; a connected graph has lambda_2 >= 4 / N^2 > tau,
       so the connected / disconnected verdict of :func:`connectivity_tol` is unchanged.)
    3. Connected, N <= ``dense_max`` (default :data:`DENSE_EIGEN_MAX_VERTICES`):
       :func:`~safeswarm._spectra.kth_eigenvalue` of the dense L, clipped at 0 -- the same
       computation as :func:`algebraic_connectivity`.
    4. Connected, larger N: ARPACK Lanczos in shift-invert mode (``eigsh``; it runs on
       BLAS, so unlike the dense path its last bits depend on the CPU) for the two
       eigenvalues nearest sigma = -4 / N^2, i.e. 0 and lambda_2. A connected graph has
       lambda_2 >= 4 / (N diam) > 4 / N^2 (Mohar, 1991), so in the transformed spectrum
       1 / (lambda + 4 / N^2) lambda_2 stands well apart from lambda_3 and Lanczos converges in
       a few dozen steps even for a path; full accuracy (tol = 0) and a fixed start vector, so
       the value is reproducible. Measured relative error against the dense solver: ~1e-13
       on random geometric graphs of 400-1000 vertices, 2e-11 on a path of 1000 vertices
       (lambda_2 = 1e-5), 7e-12 on a path of 3000 (lambda_2 = 1e-6); the tests hold it to 1e-9.
    """
    n = lap.shape[0]
    if n < 2:
        return 0.0
    n_comp, _ = connected_components(lap, directed=False)
    if n_comp > 1:
        return 0.0
    dense_max = DENSE_EIGEN_MAX_VERTICES if dense_max is None else dense_max
    if n <= max(dense_max, 3):
        # the adjacency back from L's off-diagonal, so the very matrix of laplacian(adj)
        dense = laplacian(lap.toarray() < 0.0)
        return float(max(kth_eigenvalue(dense, 1), 0.0))
    v0 = np.cos(np.arange(n, dtype=float))  # fixed: ARPACK's default start is random
    w = eigsh(
        sp.csc_matrix(lap), k=2, sigma=-4.0 / n**2, which="LM", tol=0.0, v0=v0, ncv=min(n, 20),
        return_eigenvectors=False,
    )  # fmt: skip
    return float(max(np.sort(w)[1], 0.0))
