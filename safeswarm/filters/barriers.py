"""Barrier ingredients shared by the optimisation-based filters (CBF-QP and MPC).

- :func:`all_pairs`: the fixed pair list (i < j) that gives the QPs a sparsity pattern that
  never changes, so that their structure is built once per fleet size;
- :func:`connectivity_pairs`: which links a filter protects — the edges of a minimum
  spanning tree of the communication graph (connectivity without freezing every edge), or
  every current edge; :func:`may_be_linked` a superset of them that is cheap to compute and
  :func:`outside_every_tree` the pairs that no spanning tree can contain;
- :func:`smooth_fiedler`: lambda_2 of a smoothly weighted Laplacian and its gradient, for a
  single barrier on algebraic connectivity;
- :func:`input_polygon`: the inscribed polygon that replaces |u| <= U_max in a QP;
- pruning (``prune=True`` of the CBF and MPC filters): :func:`pairs_within` the pairs closer
  than a radius (a k-d tree instead of all N (N - 1) / 2), :func:`pair_links` the links of
  :func:`connectivity_pairs` over such a list (a sparse spanning tree, the same tree), and
  :func:`collision_reach` the distance beyond which a one-step CBF collision row cannot bind.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import scipy.sparse as sp
from numba import njit
from scipy.sparse.csgraph import minimum_spanning_tree
from scipy.spatial import cKDTree

from safeswarm import _libm as libm
from safeswarm.geo import times_matrix_t
from safeswarm.graph import pairwise_distances

__all__ = [
    "EdgeChoice",
    "all_pairs",
    "collision_reach",
    "connectivity_pairs",
    "in_sorted",
    "input_polygon",
    "may_be_linked",
    "outside_every_tree",
    "pair_links",
    "pairs_within",
    "polygon_projection",
    "smooth_fiedler",
    "smooth_weights",
    "spanning_forest",
]

EdgeChoice = Literal["mst", "all", "lambda2"]


def all_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices (i, j), i < j, of the N (N - 1) / 2 pairs in a fixed (row-major) order."""
    return np.triu_indices(n, k=1)


def pairs_within(q: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices (i, j), i < j, of the pairs with |q_i - q_j| <= ``radius`` [m].

    In the order of :func:`all_pairs` (row-major), so that a stable sort over them breaks
    ties as over all pairs.

    A k-d tree (``scipy.spatial.cKDTree.query_pairs``): O(N log N + pairs found) instead of the
    N (N - 1) / 2 pairs.
    """
    n = q.shape[0]
    if n < 2 or not np.isfinite(radius):
        return all_pairs(n)
    found = cKDTree(q).query_pairs(float(radius), output_type="ndarray")
    if found.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    i, j = np.minimum(found[:, 0], found[:, 1]), np.maximum(found[:, 0], found[:, 1])
    order = np.argsort(i.astype(np.int64) * n + j, kind="stable")
    return i[order].astype(np.int64), j[order].astype(np.int64)


def in_sorted(x: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """``np.isin(x, keys)`` for ``keys`` in increasing order: a binary search per element.

    O(len(x) log len(keys)) with no sort of the two arrays (pair keys i N + j of row-major
    pair lists, :func:`pairs_within`, are increasing), the same booleans as ``np.isin``.
    """
    if keys.size == 0:
        return np.zeros(np.shape(x), dtype=bool)
    at = np.minimum(np.searchsorted(keys, x), keys.size - 1)
    return keys[at] == x


def _links_without_tree(linked: np.ndarray, choice: str) -> np.ndarray | None:
    """The link mask of the choices that need no spanning tree, given the edge mask ``linked``.

    ``linked`` is d < R_com: every edge for "all", none for "lambda2"; None for "mst".
    """
    if choice == "all":
        return linked
    if choice == "lambda2":
        return np.zeros_like(linked)
    if choice != "mst":
        raise ValueError(f"edges: expected 'mst', 'all' or 'lambda2', got {choice!r}")
    return None


def pair_links(
    q: np.ndarray,
    i: np.ndarray,
    j: np.ndarray,
    r_com: float,
    choice: str,
    delivered: np.ndarray | None = None,
) -> np.ndarray:
    """:func:`connectivity_pairs` over the listed pairs (row-major, i < j): boolean (P,).

    The list must hold every threshold-graph edge d < R_com (e.g. :func:`pairs_within` at
    R_com); then the mask is exactly that of :func:`connectivity_pairs` on these pairs: the
    same distances (``np.hypot`` of the same differences), the same weights d + 1 in the same
    row-major order, hence the same minimum spanning forest (:func:`spanning_forest`).
    ``delivered`` (N, N) bool, as there, keeps only the delivered edges.
    """
    n = q.shape[0]
    rel = q[i] - q[j]
    dist = np.hypot(rel[:, 0], rel[:, 1])
    linked = dist < r_com
    if delivered is not None:
        linked &= delivered[i, j]
    mask = _links_without_tree(linked, choice)
    if mask is not None:
        return mask
    return _forest_links(linked, i, j, dist, n)


def collision_reach(r_c: float, gamma: float, dt: float, u_max: float, v_max: float) -> float:
    """Distance [m] from which the one-step CBF collision row of a pair cannot bind.

    With D = 2 dt v_max (the currents' relative drift over dt, |v^_i - v^_j| <= 2 v_max) and
    B = 4 dt U_max (the relative control's most: 2 dt |p| (U_i + U_j) <= 2 dt |p| 2 U_max),
    a pair at distance d >= D + B has |p| >= d - D and its row's lower bound
    b (normalised) <= -(U_i + U_j) / sqrt 2 (switched off) as soon as

        |p|^2 - 2 dt |p| (U_i + U_j) >= r_c^2 + (1 - gamma) (d^2 - r_c^2);

    the left side is >= (d - D)(d - D - B) >= (d - c)^2 with c = D + B, and
    (d - c)^2 >= gamma r_c^2 + (1 - gamma) d^2 holds for d >= (c + sqrt((1 - gamma) c^2 +
    gamma^2 r_c^2)) / gamma. (gamma = 1: d >= r_c + 2 dt (v_max + 2 U_max), the reach bound;
    a smaller gamma asks the barrier to decay, so rows bind farther out.) The result carries
    a relative 1e-6 and 1 m against rounding.
    """
    c = 2.0 * dt * v_max + 4.0 * dt * u_max
    d = (c + np.sqrt((1.0 - gamma) * c**2 + gamma**2 * r_c**2)) / gamma
    return float(max(d, c) * (1.0 + 1e-6) + 1.0)


@njit(cache=True)
def _kruskal(i, j, w, n):  # pragma: no cover - compiled
    """(forest mask over the edges (i, j) weighted ``w``, tied) by Kruskal's algorithm.

    Edges in increasing weight, each kept when it joins two trees (union-find with path
    halving). ``tied`` is True, and the mask empty, when two weights are equal: only with
    distinct weights is the minimum spanning forest unique, hence the same as any other
    algorithm's (scipy's).
    """
    order = np.argsort(w, kind="mergesort")
    keep = np.zeros(w.size, dtype=np.bool_)
    for k in range(1, order.size):
        if w[order[k]] == w[order[k - 1]]:
            return keep, True
    parent = np.arange(n)
    for k in order:
        a, b = i[k], j[k]
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        while parent[b] != b:
            parent[b] = parent[parent[b]]
            b = parent[b]
        if a != b:
            parent[b] = a
            keep[k] = True
    return keep, False


def spanning_forest(i: np.ndarray, j: np.ndarray, w: np.ndarray, n: int) -> np.ndarray:
    """Boolean mask of the edges (i, j) (i < j, row-major) in a minimum spanning forest.

    The forest minimises sum w_e over the edges of each connected component of the graph on
    N = ``n`` vertices; ``w`` > 0. With distinct weights it is unique and computed by a
    compiled Kruskal pass (microseconds for a fleet's links, against hundreds of microseconds
    for scipy's sparse matrices: ``benchmarks/bench_spanning_forest.py``); with ties, it is scipy's
    (:func:`scipy.sparse.csgraph.minimum_spanning_tree` of the CSR matrix of the edges), as
    before, so that ties are broken as they always were.
    """
    i = np.ascontiguousarray(i, dtype=np.int64)
    j = np.ascontiguousarray(j, dtype=np.int64)
    w = np.ascontiguousarray(w, dtype=np.float64)
    keep, tied = _kruskal(i, j, w, n)
    if not tied:
        return keep
    tree = minimum_spanning_tree(sp.csr_matrix((w, (i, j)), shape=(n, n))).tocoo()
    keys = np.minimum(tree.row, tree.col).astype(np.int64) * n + np.maximum(tree.row, tree.col)
    return np.isin(i * n + j, keys)


def _forest_links(
    linked: np.ndarray, i: np.ndarray, j: np.ndarray, dist: np.ndarray, n: int
) -> np.ndarray:
    """Mask over the pairs (i, j) of the edges ``linked`` in their minimum spanning forest.

    Weighted d + 1 m (``dist`` the pairs' distances), so that coincident vessels stay linked.
    """
    e = np.flatnonzero(linked)
    mask = np.zeros(linked.size, dtype=bool)
    mask[e[spanning_forest(i[e], j[e], dist[e] + 1.0, n)]] = True
    return mask


def connectivity_pairs(
    q: np.ndarray, r_com: float, choice: str, delivered: np.ndarray | None = None
) -> np.ndarray:
    """Boolean mask over :func:`all_pairs` of the links to keep.

    ``"mst"``: the edges of a minimum spanning tree (forest, if the graph is disconnected)
    of the threshold graph weighted by distance; ``"all"``: every current edge (d < R_com);
    ``"lambda2"``: none (that option uses one barrier on :func:`smooth_fiedler` instead).
    With ``delivered`` (N, N) bool (dropped links, :attr:`Observation.links`) the threshold
    graph keeps only the delivered edges, d_ij < R_com and delivered_ij.
    """
    n = q.shape[0]
    iu, ju = all_pairs(n)
    dist = pairwise_distances(q)
    edge = dist < r_com
    if delivered is not None:
        edge &= delivered
    linked = edge[iu, ju]
    mask = _links_without_tree(linked, choice)
    if mask is not None:
        return mask
    return _forest_links(linked, iu, ju, dist[iu, ju], n)


# the threshold-graph edges recomputed with a margin of 1e-9 R_com, so that rounding can never
# leave a protected link (an edge d < R_com, see connectivity_pairs) out of the superset
_LINK_SUPERSET = 1.0 + 1e-9


def may_be_linked(dist: np.ndarray, r_com: float) -> np.ndarray:
    """Pairs that some link choice of :func:`connectivity_pairs` may protect: d < R_com (1 + 1e-9).

    A superset of the threshold-graph edges d < R_com whatever the rounding of the distances
    ``dist`` [m], so that a test on it needs no spanning tree.
    """
    return dist < r_com * _LINK_SUPERSET


def smooth_weights(d2: np.ndarray, r_com: float) -> tuple[np.ndarray, np.ndarray]:
    """a(d^2) = exp((1 - d^2/R^2)^2) - 1 inside R (0 outside) and its derivative da/d(d^2)."""
    s = np.maximum(1.0 - d2 / r_com**2, 0.0)  # weights vanish outside R (no overflow)
    inside = s > 0
    e = libm.exp(s**2)
    a = np.where(inside, e - 1.0, 0.0)
    da = np.where(inside, e * 2.0 * s * (-1.0 / r_com**2), 0.0)
    return a, da


def smooth_fiedler(q: np.ndarray, r_com: float) -> tuple[float, np.ndarray]:
    """lambda_2 of the Laplacian with weights a_ij = a(|q_ij|^2) and its gradient (N, 2).

    With v the unit Fiedler vector (simple eigenvalue),
    d lambda_2 / d q_i = sum_j (d a_ij / d q_i) (v_i - v_j)^2 and
    d a_ij / d q_i = a'(d^2) 2 (q_i - q_j).
    """
    diff = q[:, None, :] - q[None, :, :]
    d2 = np.einsum("ijc,ijc->ij", diff, diff)
    a, da = smooth_weights(d2, r_com)
    np.fill_diagonal(a, 0.0)
    np.fill_diagonal(da, 0.0)
    lap = np.diag(a.sum(axis=1)) - a
    vals, vecs = np.linalg.eigh(lap)
    v = vecs[:, 1]
    sq = (v[:, None] - v[None, :]) ** 2
    grad = np.einsum("ij,ijc->ic", da * sq * 2.0, diff)
    return float(vals[1]), grad


def input_polygon(sides: int) -> tuple[np.ndarray, float]:
    """Outward normals (sides, 2) and apothem ratio cos(pi / sides) of the inscribed polygon.

    n_m . u <= U cos(pi / sides) for all m keeps u inside the circle |u| <= U, touching it at
    the vertices.
    """
    if sides < 8:
        raise ValueError(f"polygon_sides: need at least 8 sides, got {sides}")
    theta = 2.0 * np.pi * np.arange(sides) / sides
    return np.column_stack([np.cos(theta), np.sin(theta)]), float(np.cos(np.pi / sides))


# "strictly shorter" in the cycle test: by 1e-9 relative and 1 um, far above the rounding of
# the distances (and of the +1 m that connectivity_pairs adds to its weights)
_SHORTER, _SHORTER_ABS = 1.0 - 1e-9, 1e-6


def outside_every_tree(q: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Which pairs (i, j) no minimum spanning forest of the threshold graph can contain.

    By the cycle property, an edge that is the strictly longest of some cycle belongs to no
    minimum spanning tree (forest), whatever the tie-breaking. The test looks at triangles:
    (i, j) is out when some vessel k has |q_ik| and |q_kj| both shorter than |q_ij| by a
    relative 1e-9 and 1 um (for an edge (i, j) both are then edges too, and rounding cannot
    matter; a pair that is no edge is in no tree anyway). It is one-sided: False says
    nothing.

    Parameters
    ----------
    q : array (N, 2)
        Positions [m].
    i, j : int arrays (F,)
        The pairs.

    Returns
    -------
    array (F,) of bool
    """
    dist = pairwise_distances(q)
    d_ij = dist[i, j][:, None] * _SHORTER - _SHORTER_ABS
    return np.any((dist[i] < d_ij) & (dist[j] < d_ij), axis=1)


def polygon_projection(
    u: np.ndarray, normals: np.ndarray, bound: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Euclidean projection of each u_i onto the regular polygon {v : n_m . v <= c_i}.

    Parameters
    ----------
    u : array (N, 2)
        Points to project.
    normals : array (M, 2)
        Outward unit normals of a regular M-gon centred at 0, n_m at angle 2 pi m / M (as
        :func:`~safeswarm.filters.barriers.input_polygon` gives them).
    bound : array (N,)
        Apothems c_i > 0 (U_max,i cos(pi / M) for the inscribed input polygon).

    Returns
    -------
    u_hat : array (N, 2)
        Pi(u_i) = argmin { |v - u_i| : n_m . v <= c_i for all m }; u_i itself (bit for bit)
        where it lies inside.
    multipliers : array (N, M)
        The projection's KKT multipliers mu_im >= 0: u_i - Pi(u_i) = sum_m mu_im n_m, non-zero
        only on the active sides (one side: an edge; two adjacent sides: a vertex).

    Notes
    -----
    With m* = argmax_m n_m . u (the side whose normal is nearest u in angle) and the tangent
    t = (-n_m*,y, n_m*,x), a point outside projects onto the segment of side m*:
    Pi(u) = c n_m* + clip(t . u, -h, h) t with half-length h = c tan(pi / M); a clipped t . u
    means the vertex between side m* and its neighbour m* + sign(t . u).
    """
    u = np.asarray(u, dtype=float)
    n_sides = normals.shape[0]
    rows = np.arange(u.shape[0])
    along = times_matrix_t(u, normals)  # (N, M): n_m . u
    side = np.argmax(along, axis=1)
    nrm = normals[side]
    tan = np.column_stack([-nrm[:, 1], nrm[:, 0]])
    a = along[rows, side]
    b = np.einsum("nc,nc->n", tan, u)
    half = bound * math.tan(math.pi / n_sides)
    outside = a > bound
    b_clip = np.clip(b, -half, half)
    on_poly = bound[:, None] * nrm + b_clip[:, None] * tan
    u_hat = np.where(outside[:, None], on_poly, u)
    mult = np.zeros((u.shape[0], n_sides))
    turn = np.where(b > half, 1, np.where(b < -half, -1, 0))
    edge = outside & (turn == 0)
    mult[rows[edge], side[edge]] = a[edge] - bound[edge]
    corner = outside & (turn != 0)
    if np.any(corner):
        # u - v = alpha n_m* + beta n_m', m' the neighbour: Cramer's rule on the 2 x 2 system
        other = (side + turn) % n_sides
        d = (u - u_hat)[corner]
        n1, n2 = nrm[corner], normals[other[corner]]
        det = n1[:, 0] * n2[:, 1] - n1[:, 1] * n2[:, 0]
        mult[rows[corner], side[corner]] = (d[:, 0] * n2[:, 1] - d[:, 1] * n2[:, 0]) / det
        mult[rows[corner], other[corner]] = (n1[:, 0] * d[:, 1] - n1[:, 1] * d[:, 0]) / det
    return u_hat, mult
